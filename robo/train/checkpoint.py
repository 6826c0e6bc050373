"""Checkpoint folders: safetensors + JSON only, so loading one can execute nothing.

    <checkpoint>/
      config.json                 format, policy config, dataset features and fps, dataset
                                  fingerprint, training step, train config
      model.safetensors           inference weights (the EMA weights when the policy uses EMA)
      stats.safetensors           normalisation statistics, "<feature>/<stat>" -> tensor
      training_state.safetensors  resume only: raw weights, EMA shadow, AdamW moments, RNG state
      training_state.json         resume only: step, optimiser param groups, loss curve so far
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from robo import atomic
from robo.errors import RoboError

FORMAT = "robo.policy-checkpoint/1"
CONFIG, MODEL, STATS = "config.json", "model.safetensors", "stats.safetensors"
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
                    training_meta: Mapping[str, Any] | None = None) -> Path:
    """Write the folder atomically (a sibling temp folder renamed into place)."""
    from robo.policy.config import to_dict

    directory = Path(directory)
    tmp = directory.with_name(directory.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    used = {*policy.state_keys, *policy.image_keys, "action"}
    config = {
        "format": FORMAT,
        "policy": to_dict(policy.config),
        "features": policy.features,
        "fps": fps,
        "step": step,
        "dataset": dict(dataset or {}),
        "train": dict(train or {}),
    }
    (tmp / CONFIG).write_text(json.dumps(config, indent=2, default=_json_default))  # fsynced by replace_dir
    save_file(_cpu(weights if weights is not None else policy.state_dict()), str(tmp / MODEL))
    save_file(stats_to_tensors(stats, used), str(tmp / STATS))
    if training_state is not None:
        save_file(_cpu(training_state), str(tmp / STATE))
        (tmp / STATE_META).write_text(json.dumps(dict(training_meta or {}), indent=1, default=_json_default))
    atomic.replace_dir(tmp, directory)
    return directory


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
    return config


def read_stats(directory: str | Path) -> dict[str, dict[str, np.ndarray]]:
    path = Path(directory) / STATS
    if not path.is_file():
        raise RoboError(f"{path} not found: the checkpoint lacks its normalisation statistics (retrain it)")
    return tensors_to_stats(load_file(str(path)))


def load_policy(directory: str | Path, device: str | torch.device = "cpu"):
    """The policy of a checkpoint folder, in eval mode, from its config, stats and weights only."""
    from robo.policy import make_policy

    directory = Path(directory)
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
    policy.checkpoint_info = {k: config.get(k) for k in ("fps", "step", "dataset", "train")}
    return policy.to(device).eval()


def load_training_state(directory: str | Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    directory = Path(directory)
    if not (directory / STATE).is_file() or not (directory / STATE_META).is_file():
        raise RoboError(f"{directory} has no {STATE}: nothing to resume (run without train.resume=true)")
    return load_file(str(directory / STATE)), json.loads((directory / STATE_META).read_text())


def check_features(checkpoint_features: Mapping[str, Any], features: Mapping[str, Any], keys=None) -> None:
    """Raise a RoboError naming the first feature whose presence or shape differs (e.g. env vs policy)."""
    keys = keys if keys is not None else [k for k in checkpoint_features if k.startswith("observation.") or k == "action"]
    for key in keys:
        if key not in features:
            raise RoboError(f"the checkpoint's policy reads '{key}' but the task has no such feature "
                            f"(task features: {sorted(features)})")
        want, have = list(checkpoint_features[key]["shape"]), list(features[key]["shape"])
        if want != have:
            raise RoboError(f"feature '{key}' has shape {have} in the task but {want} in the checkpoint")
