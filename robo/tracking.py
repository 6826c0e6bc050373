"""MLflow tracking for stage runs: one run per stage, tagged for provenance.

Default store: a SQLite file at <project>/.robo/mlflow.db with artifacts in
<project>/.robo/mlartifacts, so it works with no server. A queued `dvc exp run` works in a
temporary copy of the project; DVC_ROOT names the real one, so its runs land in the same store.
`tracking.uri` points at a server; `tracking.enabled=false` turns tracking off. The log_*
functions are no-ops without an active run, so library code can call them unconditionally; they
hand each call to the stage's tracking process (robo/tracking_worker.py) and never wait for MLflow.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import subprocess
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from robo.errors import RoboError

STORE_DIR = ".robo"
_run: Any = None  # the active mlflow.ActiveRun


def store_uri(root: Path) -> str:
    return f"sqlite:///{(root / STORE_DIR / 'mlflow.db').resolve()}"


def artifact_root(root: Path) -> str:
    return (root / STORE_DIR / "mlartifacts").resolve().as_uri()


def store_root(root: Path) -> Path:
    """The project whose store a run logs to: the robo project holding DVC's own repository root
    when DVC runs the stage (a per-task pipeline's DVC project sits inside the robo project)."""
    from robo.errors import RoboError
    from robo.project import find_root

    dvc_root = os.environ.get("DVC_ROOT")
    if not (dvc_root and (Path(dvc_root) / ".dvc").is_dir()):
        return root
    try:
        return find_root(Path(dvc_root))
    except RoboError:
        return root


def params_hash(cfg: DictConfig) -> str:
    text = OmegaConf.to_yaml(cfg, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def git_commit(root: Path) -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    commit = out.stdout.strip() if out.returncode == 0 else "unknown"
    dirty = subprocess.run(["git", "status", "--porcelain", "-uno"], cwd=root, capture_output=True,
                           text=True, timeout=10).stdout.strip() if commit != "unknown" else ""
    return commit + ("-dirty" if dirty else "")


def _proc_stat(pid: int) -> tuple[int, str, str] | None:
    """(parent pid, start time, command line) of a process from /proc, or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    return int(fields[1]), fields[19], cmd


def run_group() -> str | None:
    """An id shared by every stage run of one `dvc repro`/`dvc exp run` or one `robo -m` sweep.

    ROBO_GROUP wins (set by `robo -m` for its jobs). A DVC experiment (queued or not) is
    grouped by its baseline commit: DVC keeps no id for one `dvc exp run --queue` sweep, and its
    queue runs each experiment in a process of its own. Under a plain `dvc repro` the id is the
    pid and start time of the ancestor dvc process, which all stages of one invocation share.
    """
    if os.environ.get("ROBO_GROUP"):
        return os.environ["ROBO_GROUP"]
    if "DVC_STAGE" not in os.environ:
        return None
    if os.environ.get("DVC_EXP_BASELINE_REV"):
        return f"dvc-exp-{os.environ['DVC_EXP_BASELINE_REV'][:12]}"
    pid = os.getppid()
    for _ in range(16):
        info = _proc_stat(pid)
        if info is None or pid <= 1:
            break
        ppid, start, cmd = info
        words = cmd.split()
        if any(Path(w).name == "dvc" or w.endswith("/dvc") for w in words[:2]) or " -m dvc " in f" {cmd} ":
            return f"dvc-{pid}-{start}"
        pid = ppid
    return None


def flatten(cfg: Mapping[str, Any] | DictConfig, prefix: str = "") -> dict[str, Any]:
    data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


@contextlib.contextmanager
def stage_run(stage: str, cfg: DictConfig, params: list[str], root: Path, inputs: Sequence[str] = (),
              outputs: Sequence[str] = ()) -> Iterator[Any]:
    """Open one MLflow run for a stage; mark it FAILED when the body raises. The run's tags carry
    the DVC hashes of the `paths.*` it reads (at the start) and writes (at the end): lineage.
    MLflow itself runs in a process beside the stage (robo/tracking_worker.py)."""
    global _run
    tcfg = cfg.tracking
    # Under DDP every rank runs the stage; only the global rank 0 reports.
    rank = max(int(os.environ.get(k, "0") or 0) for k in ("RANK", "LOCAL_RANK", "NODE_RANK"))
    if not tcfg.enabled or rank != 0:
        yield None
        return
    store = store_root(root)
    uri = tcfg.uri or store_uri(store)
    global _required, _uri
    _required, _uri = bool(tcfg.required), uri
    try:
        if tcfg.uri is None:
            first_use(store, tcfg.experiment)
        else:
            _server_reachable(uri)
    except TrackingFailed as exc:
        _give_up(exc, before_work=True)
        yield None
        return
    used = OmegaConf.masked_copy(cfg, [k for k in params if k in cfg])
    tags = {
        "robo.stage": stage,
        "robo.git_commit": git_commit(root),
        "robo.params_hash": params_hash(used),
    }
    for env, tag in (("DVC_STAGE", "robo.dvc_stage"), ("DVC_EXP_NAME", "robo.dvc_exp"),
                     ("DVC_EXP_BASELINE_REV", "robo.dvc_baseline")):
        if os.environ.get(env):
            tags[tag] = os.environ[env]
    group = run_group()
    if group:
        tags["robo.group"] = group
    tags.update(_hash_tags("in", cfg, inputs))
    _run = Worker({"uri": uri, "experiment": tcfg.experiment, "name": os.environ.get("DVC_STAGE") or stage,
                   "artifact_location": artifact_root(store) if tcfg.uri is None else None, "tags": tags})
    status = "FAILED"
    try:  # a stage that raises is marked FAILED
        log_params(flatten(used))
        yield _run
        set_tags(_hash_tags("out", cfg, outputs))
        status = "FINISHED"
    finally:
        worker, _run = _run, None
        if worker is not None:
            failed = worker.finish(status)
            if failed is not None and status == "FINISHED":
                _give_up(failed, before_work=not worker.opened)


class Worker:
    """The MLflow process of one stage run: calls go out as JSON lines and never wait for it."""

    def __init__(self, run: dict[str, Any]):
        import sys

        self.proc = subprocess.Popen([sys.executable, "-m", "robo.tracking_worker"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        self.opened = False  # the store answered and the run is open
        self.done = False  # the run is ended, every call made
        self.failure: TrackingFailed | None = None
        self.send(run)

    def send(self, op: dict[str, Any]) -> None:
        try:
            self.proc.stdin.write(json.dumps(op) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            self.failure = self.failure or TrackingFailed(f"the tracking process exited ({self.proc.poll()})")

    def poll(self) -> None:
        """Reads the run's opening reply if it has come, without waiting."""
        import select

        if self.opened or self.failure is not None:
            return
        if select.select([self.proc.stdout], [], [], 0)[0]:
            line = self.proc.stdout.readline()
            if not line:
                self.failure = TrackingFailed(f"the tracking process exited ({self.proc.wait()})")
            self._reply(line)

    def _reply(self, line: str) -> None:
        if not line.startswith("{"):
            return
        reply = json.loads(line)
        if "error" in reply:
            self.failure = self.failure or TrackingFailed(reply["error"])
        self.opened = self.opened or "open" in reply
        self.done = self.done or "done" in reply

    def finish(self, status: str) -> TrackingFailed | None:
        """Ends the run and waits for the process; the failure, if any."""
        self.send({"op": "end", "status": status})
        try:
            out, _ = self.proc.communicate(timeout=WORKER_WAIT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.communicate()
            return self.failure or TrackingFailed(f"the tracking process did not finish in {WORKER_WAIT_S:.0f} s")
        for line in out.splitlines():
            self._reply(line)
        if not self.done and self.failure is None:
            self.failure = TrackingFailed(f"the tracking process exited ({self.proc.returncode}) before the run ended")
        return self.failure


def _hash_tags(kind: str, cfg: DictConfig, keys: Sequence[str]) -> dict[str, str]:
    """robo.<kind>.<key>: DVC's hash of paths.<key> (and robo.<kind>.<key>/<entry> of each entry
    of a folder, which dvc.yaml may track one by one); robo.<kind>.<key>.path: the path."""
    from robo.lineage import content_hashes

    tags = {}
    for key in keys:
        path = str(cfg.paths[key])
        for entry, value in content_hashes(path).items():
            tags[f"robo.{kind}.{key}" + (f"/{entry}" if entry else "")] = value
        tags[f"robo.{kind}.{key}.path"] = path
    return tags


class TrackingFailed(Exception):
    """The tracking store did not answer after the retries."""


_required = True
_uri = ""
_failure: Exception | None = None
BUSY_TRIES = 8  # SQLite busy errors: retried with a doubling wait, 0.05 s .. 6.4 s (12.7 s in all)
FIRST_USE_WAIT_S = 120.0
WORKER_WAIT_S = 300.0  # every call retried through BUSY_TRIES, and the artifacts copied


def _retry(call):
    """`call()`, retried while the store reports it is busy or unreachable; TrackingFailed after."""
    import time

    delay = 0.05
    for attempt in range(BUSY_TRIES):
        try:
            return call()
        except Exception as exc:
            text = f"{type(exc).__name__}: {exc}"
            transient = any(s in text for s in ("database is locked", "database table is locked", "busy",
                                                "Connection", "Max retries", "timed out", "503", "502"))
            if not transient or attempt == BUSY_TRIES - 1:
                raise TrackingFailed(text.splitlines()[0][:300]) from exc
            time.sleep(delay)
            delay *= 2
    raise AssertionError("unreachable")


def _give_up(exc: TrackingFailed, before_work: bool = False) -> None:
    """The store failed: stop logging. tracking.required: a one-line error naming the store, at
    once before the stage works, else once its work is done (nothing it computed is lost);
    otherwise a warning and the stage goes on untracked."""
    global _run, _failure
    _run = None
    if _required and before_work:
        raise RoboError(_failed_message(exc)) from None
    _failure = _failure or exc
    from robo.console import warn

    warn(f"tracking store {_uri} failed ({exc}); going on without tracking")


def _failed_message(exc: Exception) -> str:
    return (f"tracking store {_uri} failed ({exc}); set tracking.required=false to go on without tracking, "
            "or tracking.enabled=false")


def _experiment(mlflow, name: str, artifact_location: str | None) -> None:
    if mlflow.get_experiment_by_name(name) is None:
        try:
            mlflow.create_experiment(name, artifact_location=artifact_location)
        except Exception:
            if mlflow.get_experiment_by_name(name) is None:
                raise
    mlflow.set_experiment(name)


def first_use(store: Path, experiment: str) -> None:
    """Create and migrate the embedded store once, under a file lock, before any run logs:
    MLflow's schema migration races itself when several stages start on a new project."""
    import fcntl
    import time

    folder = store / STORE_DIR
    folder.mkdir(parents=True, exist_ok=True)
    marker = folder / "mlflow.ready"
    if marker.exists():
        return
    with open(folder / "mlflow.lock", "a+") as lock:
        deadline = time.monotonic() + FIRST_USE_WAIT_S
        while True:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise TrackingFailed(f"waited {FIRST_USE_WAIT_S:.0f} s for another process to create "
                                         f"{folder / 'mlflow.db'}") from None
                time.sleep(0.1)
        try:
            if marker.exists():  # another process created it while this one waited
                return
            from mlflow.tracking import MlflowClient

            uri = store_uri(store)
            client = MlflowClient(uri)  # creating the client creates and migrates the database
            if client.get_experiment_by_name(experiment) is None:
                client.create_experiment(experiment, artifact_location=artifact_root(store))
            from robo import atomic

            atomic.write_text(marker, uri + "\n")
        except TrackingFailed:
            raise
        except Exception as exc:
            raise TrackingFailed(f"{type(exc).__name__}: {str(exc).splitlines()[0][:300]}") from exc
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _server_reachable(uri: str) -> None:
    """Fail fast when a tracking server does not answer (MLflow's own client retries for minutes)."""
    if not uri.startswith(("http://", "https://")):
        return
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(uri.rstrip("/") + "/health", timeout=5) as resp:
            resp.read()
    except (urllib.error.URLError, OSError, TimeoutError) as exc:
        raise TrackingFailed(f"no tracking server answers at {uri} ({getattr(exc, 'reason', exc)})") from None


def _logged(op: dict[str, Any]) -> None:
    """One call to the tracking process; a store that failed before the work stops the stage
    as soon as its answer is in (tracking.required), else the stage goes on untracked."""
    if _run is None:
        return
    _run.send(op)
    _run.poll()
    if _run.failure is not None and not _run.opened and _required:
        failure = _run.failure
        _run.finish("FAILED")
        _give_up(failure, before_work=True)


def active() -> bool:
    return _run is not None


def log_params(params: Mapping[str, Any]) -> None:
    if _run is None:
        return
    from robo.secrets import REDACTED, is_secret

    items = [(k, REDACTED if is_secret(k) and v is not None else "null" if v is None else str(v)[:6000])
             for k, v in params.items()]
    for i in range(0, len(items), 100):  # the store takes batches of at most 100 params
        _logged({"op": "params", "params": dict(items[i : i + 100])})


def metric_name(key: str) -> str:
    """A name MLflow's stores accept (alphanumerics, '_', '-', '.', ' ', ':', '/'): sync@300ms -> sync/300ms."""
    return re.sub(r"[^A-Za-z0-9_\-. :/]", "_", key.replace("@", "/"))


def log_metrics(metrics: Mapping[str, Any], step: int | None = None) -> None:
    if _run is None:
        return
    numeric = {metric_name(k): float(v) for k, v in metrics.items()
               if isinstance(v, (int, float)) and not isinstance(v, bool)}
    if numeric:
        _logged({"op": "metrics", "metrics": numeric, "step": step})


def set_tags(tags: Mapping[str, Any]) -> None:
    _logged({"op": "tags", "tags": {k: str(v) for k, v in tags.items()}})


def log_artifact(path: str | Path, artifact_path: str | None = None) -> None:
    _logged({"op": "artifact", "path": str(Path(path).resolve()), "artifact_path": artifact_path})


def log_artifacts(directory: str | Path, artifact_path: str | None = None) -> None:
    _logged({"op": "artifacts", "path": str(Path(directory).resolve()), "artifact_path": artifact_path})
