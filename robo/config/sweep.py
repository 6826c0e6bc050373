"""`robo <stage> -m ...`: expand a Hydra sweep and run each job as its own `robo` process.

The jobs go through Hydra's launcher, so `hydra/launcher=slurm` (conf/hydra/launcher/slurm.yaml,
over hydra-submitit-launcher, the `slurm` extra) sends the same sweep to a cluster. Every job of one
sweep carries the same ROBO_GROUP, which becomes the `robo.group` tag of its MLflow run. Each job's
output goes to <sweep dir>/job-NNNN.log, whatever launcher ran it, and a failed job's error names it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from robo.console import console
from robo.errors import RoboError


def expand(overrides: list[str]) -> list[list[str]]:
    """The job override lists of a sweep, as Hydra's basic sweeper would form them."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    plain = [o for o in overrides if not o.startswith("hydra")]
    try:
        parsed = OverridesParser.create().parse_overrides(plain)
    except HydraException as exc:
        raise RoboError(f"bad sweep override: {str(exc).splitlines()[0]}") from None
    batches = BasicSweeper.split_arguments(parsed, max_batch_size=None)
    return [list(job) for batch in batches for job in batch]


def job_command(stage: str, overrides: list[str], quiet: bool, params: Path | None) -> list[str]:
    cmd = [sys.executable, "-m", "robo", stage, *overrides]
    if params is not None:
        cmd += ["--params", str(params)]
    if quiet:
        cmd.append("--quiet")
    return cmd


class _Job:
    """The task function Hydra's launcher calls once per job (picklable for remote launchers)."""

    def __init__(self, stage: str, root: str, group: str, quiet: bool, params: Path | None,
                 outputs: dict[tuple[str, ...], dict[str, str]]):
        self.stage, self.root, self.group, self.quiet, self.params = stage, root, group, quiet, params
        self.outputs = outputs  # job overrides -> the paths.* it writes, from its own config

    def __call__(self, cfg) -> int:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        job = list(hc.overrides.task)
        overrides = list(job)
        # Jobs must not overwrite each other's outputs: each writes beside the usual path,
        # e.g. data/checkpoints/diffusion@train.seed=1.
        tag = ",".join(o.replace("/", "-").replace("'", "").replace('"', "") for o in overrides)
        tag = tag or f"job{hc.job.num}"
        for key, path in self.outputs.get(tuple(sorted(overrides)), {}).items():
            if not any(o.startswith(f"paths.{key}=") for o in overrides):
                overrides.append(f"paths.{key}='{path}@{tag}'")  # quoted: the tag has , and =
        env = {**os.environ, "ROBO_GROUP": self.group}
        cmd = job_command(self.stage, overrides, self.quiet, self.params)
        status = Path(hc.sweep.dir) / f"job-{hc.job.num:04d}.json"
        log = status.with_suffix(".log")
        log.parent.mkdir(parents=True, exist_ok=True)
        proc = subprocess.Popen(cmd, cwd=self.root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, errors="replace")
        console.print(f"job pid {proc.pid}: robo {self.stage} {' '.join(overrides)}", markup=False,
                      soft_wrap=True)  # one line, even in a log 80 columns wide
        # A log written as the job goes (not atomically: `tail -f` it), and still echoed, so
        # the terminal or submitit's own log shows the job as before.
        with log.open("w") as out:
            lock = threading.Lock()
            tees = [threading.Thread(target=_tee, args=(pipe, echo, out, lock))
                    for pipe, echo in ((proc.stdout, sys.stdout), (proc.stderr, sys.stderr))]
            for t in tees:
                t.start()
            code = proc.wait()
            for t in tees:
                t.join()
        # The exit code goes to a file in the sweep folder (shared storage on a cluster), so the
        # sweeping process can report failed jobs whatever launcher ran them.
        from robo import atomic
        from robo.secrets import redact_overrides

        atomic.write_json(status, {"job": redact_overrides(job), "overrides": redact_overrides(overrides),
                                   "exit_code": code,
                                   "log": str(log), "launcher_log": _launcher_log()})
        return code


def _tee(pipe, echo, out, lock: threading.Lock) -> None:
    for line in pipe:
        with lock:
            out.write(line)
            out.flush()
        echo.write(line)
        echo.flush()


def _launcher_log() -> str | None:
    """submitit's own stderr file of this job, when submitit runs it (None otherwise)."""
    submitit = sys.modules.get("submitit")  # imported by its worker; not a dependency of robo
    try:
        return str(submitit.JobEnvironment().paths.stderr) if submitit else None
    except RuntimeError:  # submitit imported, but this is no submitit job
        return None


def _shown(path: str) -> str:
    """`path` relative to the working folder when inside it: what a user types next."""
    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


def multirun(stage: str, overrides: list[str], root: Path, quiet: bool = False,
             params: Path | None = None) -> int:
    """Validate every job's config first, then launch; return the exit code."""
    import hydra

    from robo.config.compose import compose, load_params
    from robo.config.validate import validate
    from stages import stages

    jobs = expand(overrides)
    writes = stages()[stage].outputs
    outputs = {}
    for job in jobs:  # fail before any work starts, with the one-line schema error
        cfg = validate(load_params(params, job) if params is not None else compose(job, root))
        # where this job writes, from the config it will run with (the params file's, with --params)
        if len(jobs) > 1:
            outputs[tuple(sorted(job))] = {key: str(cfg.paths[key]) for key in writes}
    sweep_id = time.strftime("%Y%m%d-%H%M%S") + f"-{os.getpid()}"
    group = f"sweep-{stage}-{sweep_id}"
    console.print(f"sweep {group}: {len(jobs)} job(s)")
    task = _Job(stage, str(root), group, quiet, params, outputs)
    sweep_dir = root / ".robo" / "sweeps" / sweep_id
    hydra_args = [
        "--multirun",
        *overrides,
        f"hydra.sweep.dir={sweep_dir}",
        "hydra.job.chdir=false",
        f"hydra.job.name=robo-{stage}",  # the name squeue shows for a SLURM job
    ]
    argv = sys.argv
    sys.argv = ["robo", *hydra_args]
    code = 0
    try:
        main = hydra.main(config_path=str(root / "conf"), config_name="config", version_base=None)
        main(task)()
    except SystemExit as exc:  # hydra reports its own errors (and a launcher's) and exits
        code = int(exc.code or 0)
    finally:
        sys.argv = argv
        from hydra.core.global_hydra import GlobalHydra

        GlobalHydra.instance().clear()
    results = {int(p.stem[4:]): json.loads(p.read_text()) for p in sweep_dir.glob("job-*.json")}
    if code and not results:
        return code  # nothing ran: hydra's message is the story
    failed = [f"{' '.join(r['job'])}: log {_shown(r['log'])}"
              + (f", submitit log {_shown(r['launcher_log'])}" if r.get("launcher_log") else "")
              for _, r in sorted(results.items()) if r["exit_code"] != 0]
    failed += [f"{' '.join(job)}: did not report, see {_shown(str(sweep_dir))}"
               for n, job in enumerate(jobs) if n not in results]
    if failed:
        raise RoboError(f"sweep {group}: {len(failed)} of {len(jobs)} job(s) failed ({'; '.join(failed)})")
    if code:
        return code
    console.print(f"sweep {group}: {len(jobs)} job(s) succeeded")
    return 0
