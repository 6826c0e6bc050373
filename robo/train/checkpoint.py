"""Checkpoint folders: safetensors + JSON only, so loading one can execute nothing.

    <checkpoint>/
      config.json                 format, policy config, dataset features and fps, dataset
                                  fingerprint, training step, train config
      model.safetensors           inference weights (the EMA weights when the policy uses EMA)
      stats.safetensors           normalisation statistics, "<feature>/<stat>" -> tensor
      training_state.safetensors  resume only: raw weights, EMA shadow, AdamW moments, RNG state
      training_state.json         resume only: step, optimiser param groups, loss curve so far
    .<checkpoint>.history/step-N/ the previous train.keep_checkpoints - 1 checkpoints
    .<checkpoint>.saving/         a save in progress (see save_checkpoint, recover, latest)

config.json lists every file with its size, so a torn or half-written folder is never mistaken
for a checkpoint.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from robo import atomic
from robo.errors import RoboError

FORMAT = "robo.policy-checkpoint/1"
CONFIG, MODEL, STATS = "config.json", "model.safetensors", "stats.safetensors"
# policy keys added after this format was fixed, with the value that reproduces what a checkpoint
# written before them did, so it loads and behaves as it was trained
ADDED_POLICY_KEYS = {"state": True, "state_noise": 0.0, "film": False, "steps_factor": 1.0}
ADDED_KEYS_OF = {"vla": {"keypoint_tokens": False, "instruction_dropout": 0.0, "guidance_scale": 1.0,
                         "entity_tokens": False, "entity_grounding": False,
                         "instruction_tokens": True, "grounding_contrast": False, "blind": False}}
STATE, STATE_META = "training_state.safetensors", "training_state.json"


# ---- statistics and the dataset fingerprint --------------------------------------------------------
def stats_to_tensors(stats: Mapping[str, Mapping[str, Any]], keys=None) -> dict[str, torch.Tensor]:
    out = {}
    for feature, per in stats.items():
        if keys is not None and feature not in keys:
            continue
        for name, value in per.items():
            arr = np.asarray(value)
            if arr.dtype.kind not in "fiu":
                continue
            arr = arr.astype(np.float32) if arr.dtype.kind == "f" else arr.astype(np.int64)
            out[f"{feature}/{name}"] = torch.from_numpy(np.ascontiguousarray(arr))
    return out


def tensors_to_stats(tensors: Mapping[str, torch.Tensor]) -> dict[str, dict[str, np.ndarray]]:
    stats: dict[str, dict[str, np.ndarray]] = {}
    for key, value in tensors.items():
        feature, _, name = key.rpartition("/")
        stats.setdefault(feature, {})[name] = value.numpy()
    return stats


def dataset_fingerprint(root: str | Path) -> dict[str, Any]:
    """Content hash of the dataset's meta/ folder, plus its DVC md5 when dvc.lock or a .dvc file has one."""
    root = Path(root)
    digest = hashlib.sha256()
    meta = root / "meta"
    if meta.is_dir():
        for path in sorted(p for p in meta.rglob("*") if p.is_file()):
            digest.update(str(path.relative_to(meta)).encode() + b"\0" + path.read_bytes())
    out: dict[str, Any] = {"path": str(root), "meta_sha256": digest.hexdigest()}
    md5 = _dvc_md5(root)
    if md5:
        out["dvc_md5"] = md5
    return out


def _dvc_md5(root: Path) -> str | None:
    """The md5 DVC recorded for the dataset folder: dvc.lock (in the working dir) or <root>.dvc."""
    import yaml

    rel = os.path.normpath(os.path.relpath(root.resolve(), Path.cwd().resolve()))
    sources = []
    if Path("dvc.lock").is_file():
        sources.append((Path("dvc.lock"), rel))
    if Path(f"{root}.dvc").is_file():
        sources.append((Path(f"{root}.dvc"), root.name))
    for path, wanted in sources:
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError:
            continue
        groups = list((data.get("stages") or {}).values()) if "stages" in data else [data]
        for group in groups:
            for out in (group or {}).get("outs") or []:
                if os.path.normpath(str(out.get("path", ""))) == wanted and out.get("md5"):
                    return str(out["md5"])
    return None


# ---- optimiser state <-> tensors ---------------------------------------------------------------
def optimizer_to_tensors(state: Mapping[str, Any]) -> tuple[dict[str, torch.Tensor], list[dict]]:
    tensors = {}
    for idx, per in state["state"].items():
        for name, value in per.items():
            t = value if isinstance(value, torch.Tensor) else torch.tensor(value)
            tensors[f"optim/{idx}/{name}"] = t.detach().cpu().contiguous()
    groups = [{k: (list(v) if isinstance(v, tuple) else v) for k, v in g.items()} for g in state["param_groups"]]
    return tensors, groups


def optimizer_from_tensors(tensors: Mapping[str, torch.Tensor], groups: list[dict]) -> dict[str, Any]:
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        if key.startswith("optim/"):
            _, idx, name = key.split("/", 2)
            state.setdefault(int(idx), {})[name] = value
    return {"state": state, "param_groups": [{k: (tuple(v) if k == "betas" else v) for k, v in g.items()}
                                             for g in groups]}


# ---- save / load -------------------------------------------------------------------------------
def _cpu(tensors: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().cpu().contiguous() for k, v in tensors.items()}


def save_checkpoint(directory: str | Path, policy, *, stats: Mapping[str, Any], fps: float,
                    step: int, weights: Mapping[str, torch.Tensor] | None = None,
                    dataset: Mapping[str, Any] | None = None, train: Mapping[str, Any] | None = None,
                    training_state: Mapping[str, torch.Tensor] | None = None,
                    training_meta: Mapping[str, Any] | None = None, keep: int = 2,
                    archive: bool = True) -> Path:
    """Write the checkpoint durably and atomically; the previous one moves to the history, which
    keeps the newest `keep - 1`. At every instant `directory` or the history holds a complete one.

    Order: the files into `.<name>.saving/` (config.json last: its manifest of file sizes marks
    the folder complete), fsync all, exchange with `directory` in one step, move the previous
    checkpoint (now at `.saving`) into the history, prune. `recover` finishes or undoes any of
    these steps after a crash. `archive=False` (the first save of a new run) drops the previous
    checkpoint instead: it belongs to another run.
    """
    from robo.policy.config import to_dict

    directory = Path(directory)
    recover(directory, keep)
    tmp = saving_path(directory)
    tmp.mkdir(parents=True)
    used = {*policy.state_keys, *policy.image_keys, "action"}
    save_file(_cpu(weights if weights is not None else policy.state_dict()), str(tmp / MODEL))
    save_file(stats_to_tensors(stats, used), str(tmp / STATS))
    if training_state is not None:
        save_file(_cpu(training_state), str(tmp / STATE))
        (tmp / STATE_META).write_text(json.dumps(dict(training_meta or {}), indent=1, default=_json_default))
    _fault("files")
    config = {
        "format": FORMAT, "policy": to_dict(policy.config), "features": policy.features, "fps": fps,
        "step": step, "dataset": dict(dataset or {}), "train": dict(train or {}),
        "policy_extra": policy.extra_config(),  # e.g. a frozen encoder's identity, checked on load
        "files": {p.name: p.stat().st_size for p in sorted(tmp.iterdir())},
    }
    from robo.secrets import redact

    (tmp / CONFIG).write_text(json.dumps(redact(config), indent=2, default=_json_default))
    atomic.fsync_tree(tmp)
    _fault("written")
    if not directory.exists():
        os.replace(tmp, directory)
    elif atomic.exchange(tmp, directory):
        atomic.fsync_dir(directory.parent)
        _fault("exchanged")
        _archive(directory, tmp, keep if archive else 1)
    else:  # no atomic exchange here: the previous one goes to the history first
        _archive(directory, directory, keep if archive else 1)
        _fault("exchanged")
        os.replace(tmp, directory)
    atomic.fsync_dir(directory.parent)
    _fault("done")
    return directory


def saving_path(directory: Path) -> Path:
    return directory.with_name(f".{directory.name}.saving")


def history_path(directory: Path) -> Path:
    return directory.with_name(f".{directory.name}.history")


def complete_step(folder: Path) -> int | None:
    """The step of a complete checkpoint folder (its manifest matches its files); None otherwise."""
    try:
        config = json.loads((folder / CONFIG).read_text())
        files = config["files"]
        if config.get("format") != FORMAT or any((folder / n).stat().st_size != size for n, size in files.items()):
            return None
        return int(config["step"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def history(directory: Path) -> list[Path]:
    """Older kept checkpoints, newest first."""
    folder = history_path(Path(directory))
    return sorted(folder.glob("step-*"), reverse=True) if folder.is_dir() else []


def _archive(directory: Path, previous: Path, keep: int) -> None:
    """Move the complete checkpoint at `previous` into the history; keep the newest keep - 1."""
    step = complete_step(previous)
    folder = history_path(directory)
    if step is not None and keep > 1:
        folder.mkdir(exist_ok=True)
        target = folder / f"step-{step:09d}"
        if target.exists():
            shutil.rmtree(target)
        os.replace(previous, target)
        atomic.fsync_dir(folder)
    elif previous.exists():
        shutil.rmtree(previous)
    for old in history(directory)[max(keep - 1, 0):]:
        shutil.rmtree(old)
    _fault("archived")


def start_fresh(directory: str | Path) -> None:
    """A new (not resumed) run: the history and any half-done save of an earlier run go."""
    directory = Path(directory)
    for folder in (history_path(directory), saving_path(directory)):
        shutil.rmtree(folder, ignore_errors=True)


def recover(directory: str | Path, keep: int = 2) -> dict[str, str]:
    """Finish or undo a save a crash interrupted (the writer's side; readers use `latest`)."""
    directory = Path(directory)
    tmp = saving_path(directory)
    done: dict[str, str] = {}
    if not tmp.exists():
        return done
    tmp_step, dir_step = complete_step(tmp), complete_step(directory)
    if dir_step is None and tmp_step is not None and not directory.exists():
        os.replace(tmp, directory)  # the new one was complete: roll forward
        done["rolled_forward"] = f"step {tmp_step}"
    elif tmp_step is not None and dir_step is not None and tmp_step < dir_step:
        _archive(directory, tmp, keep)  # exchanged already: the previous one goes to the history
        done["archived"] = f"step {tmp_step}"
    else:
        shutil.rmtree(tmp)  # a save that never committed
        done["discarded"] = "incomplete save" if tmp_step is None else f"unswapped step {tmp_step}"
    atomic.fsync_dir(directory.parent)
    return done


def latest(directory: str | Path) -> Path:
    """The newest complete checkpoint: `directory`, or after an interrupted save the one it left
    (read-only; the next save repairs the folder)."""
    directory = Path(directory)
    if complete_step(directory) is not None or not directory.parent.is_dir():
        return directory
    found = [(step, p) for p in (saving_path(directory), *history(directory))
             if (step := complete_step(p)) is not None]
    if not found:
        return directory  # read_config names what is missing
    step, path = max(found, key=lambda sp: sp[0])
    from robo.console import warn

    warn(f"{directory} is incomplete (an interrupted save); using step {step} from {path}")
    return path


def _fault(point: str) -> None:
    """A crash point of the crash tests (robo/faults.py: ROBO_TEST_FAULTS=checkpoint.<point>)."""
    from robo.faults import crash

    crash(f"checkpoint.{point}")


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def read_config(directory: str | Path) -> dict[str, Any]:
    directory = Path(directory)
    path = directory / CONFIG
    if not path.is_file():
        raise RoboError(f"{path} not found: {directory} is not a policy checkpoint (run `robo train`)")
    config = json.loads(path.read_text())
    if config.get("format") != FORMAT:
        raise RoboError(f"{path}: format {config.get('format')!r}, expected {FORMAT!r}")
    if isinstance(config.get("policy"), dict):
        added = {**ADDED_POLICY_KEYS, **ADDED_KEYS_OF.get(config["policy"].get("name"), {})}
        for key, value in added.items():
            config["policy"].setdefault(key, value)
        # before it was opt-in, a policy read the environment state whenever its dataset had it
        recorded = "observation.environment_state" in (config.get("features") or {})
        config["policy"].setdefault("environment_state", recorded and bool(config["policy"]["state"]))
    return config


def read_stats(directory: str | Path) -> dict[str, dict[str, np.ndarray]]:
    path = Path(directory) / STATS
    if not path.is_file():
        raise RoboError(f"{path} not found: the checkpoint lacks its normalisation statistics (retrain it)")
    return tensors_to_stats(load_file(str(path)))


def load_policy(directory: str | Path, device: str | torch.device = "cpu"):
    """The policy of a checkpoint folder, in eval mode, from its config, stats and weights only."""
    from robo.policy import make_policy

    directory = latest(directory)
    config = read_config(directory)
    stats = read_stats(directory)
    path = directory / MODEL
    if not path.is_file():
        raise RoboError(f"{path} not found: the checkpoint has no weights")
    policy = make_policy(config["policy"], config["features"], stats, load_pretrained=False)
    missing, unexpected = policy.load_state_dict(load_file(str(path)), strict=False)
    if missing or unexpected:
        raise RoboError(f"{path}: weights do not match the policy config (missing {missing[:3]}, "
                        f"unexpected {unexpected[:3]})")
    policy.check_extra_config(config.get("policy_extra", {}), str(directory / CONFIG))
    policy.checkpoint_info = {k: config.get(k) for k in ("fps", "step", "dataset", "train")}
    policy.checkpoint_path = directory
    return policy.to(device).eval()


def load_training_state(directory: str | Path, keep: int = 2) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """The resumable state of a checkpoint folder, after repairing an interrupted save."""
    directory = Path(directory)
    recover(directory, keep)
    if not (directory / STATE).is_file() or not (directory / STATE_META).is_file():
        raise RoboError(f"{directory} has no {STATE}: nothing to resume (run without train.resume=true)")
    return load_file(str(directory / STATE)), json.loads((directory / STATE_META).read_text())


def check_features(checkpoint_features: Mapping[str, Any], features: Mapping[str, Any], keys=None) -> None:
    """Raise a RoboError naming the first feature whose presence or shape differs (e.g. env vs policy)."""
    if keys is None:
        keys = [k for k in checkpoint_features if k.startswith("observation.") or k == "action"]
    for key in keys:
        if key not in features:
            raise RoboError(f"the checkpoint's policy reads '{key}' but the task has no such feature "
                            f"(task features: {sorted(features)})")
        want, have = list(checkpoint_features[key]["shape"]), list(features[key]["shape"])
        if want != have:
            raise RoboError(f"feature '{key}' has shape {have} in the task but {want} in the checkpoint")
