"""Per-task DVC pipelines (pipelines/<name>/) derived from the default dvc.yaml.

Each per-task pipeline is its own DVC project inside the git repository (`dvc init --subdir`):
its own params.yaml (`robo compose +experiment=... -o` writes it), dvc.lock, cache and
experiments. DVC experiments and checkouts work per project, so `dvc exp run -S` in
pipelines/pick_place/ sweeps that pipeline, and the top-level project never sees outputs of a
pipeline that has not run (DVC refuses to check out outputs without a hash).

A DVC project keeps its outputs inside itself, so the stages run from the pipeline's folder
with paths relative to it (`../../` + the project-relative `paths.*`); `robo` itself finds the
project root above and reads `paths.*` from there. Only that differs from the default dvc.yaml,
so this file is generated rather than copied by hand: `robo pipeline pick_place`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from robo.errors import RoboError

# Outputs only some tasks write: eval draws the top-view overlay for `obstacle` alone.
TASK_OUTS = {"overlay.png": {"obstacle"}}
UP = "../../"  # pipelines/<name>/ -> the project root
PATH_KEYS = ("deps", "outs", "metrics", "plots")
# What `robo pipeline` sets in each per-task DVC project's .dvc/config (relative to that .dvc/).
DVC_CONFIG = {"core": {"autostage": True, "analytics": False},
              "plots": {"html_template": f"../{UP}.dvc/plots/offline.html"}}


def derive(default: dict[str, Any], env: str | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"stages": {}}
    for stage, spec in default["stages"].items():
        spec = yaml.safe_load(yaml.safe_dump(spec))  # deep copy
        body = spec.get("do", spec)
        for key in PATH_KEYS:
            if key in body:
                body[key] = [_up(entry) for entry in body[key]]
        if env is not None and "outs" in body:
            body["outs"] = [o for o in body["outs"] if _written_by(o, env)]
        out["stages"][stage] = spec
    return out


def _up(entry: str | dict) -> str | dict:
    """A dvc.yaml path entry, relative to pipelines/<name>/ instead of the project root."""
    if isinstance(entry, str):
        return UP + entry
    ((path, options),) = entry.items()
    return {UP + path: options}


def _written_by(out: str | dict, env: str) -> bool:
    """Whether a task writes this output: everything but the TASK_OUTS of other tasks."""
    path = out if isinstance(out, str) else next(iter(out))
    tasks = TASK_OUTS.get(Path(path).name)
    return tasks is None or env in tasks


def render(root: Path, name: str) -> str:
    default = yaml.safe_load((root / "dvc.yaml").read_text())
    params = root / "pipelines" / name / "params.yaml"
    env = None
    if params.is_file():
        env = (yaml.safe_load(params.read_text()) or {}).get("env", {}).get("name")
    header = (f"# Generated from the top-level dvc.yaml by `robo pipeline {name}`; do not edit by hand.\n"
              f"# Its own DVC project: run DVC here (`cd pipelines/{name} && dvc repro`, `dvc exp run -S ...`).\n"
              f"# Parameters: params.yaml (`robo compose +experiment={name}_cpu -o pipelines/{name}/params.yaml`).\n")
    return header + yaml.safe_dump(derive(default, env), sort_keys=False, width=100)


def project_problems(root: Path, name: str) -> list[str]:
    """What is missing from pipelines/<name>/ as its own DVC project (empty when it is one)."""
    from dvc.config import Config

    folder = root / "pipelines" / name
    if not (folder / ".dvc" / "config").is_file():
        return [f"pipelines/{name}/.dvc/config is missing"]
    config = Config(dvc_dir=str(folder / ".dvc"), validate=False).load_one("repo")
    return [f"pipelines/{name}/.dvc/config: {section}.{key} is not {value!r}"
            for section, keys in DVC_CONFIG.items() for key, value in keys.items()
            if str(config.get(section, {}).get(key)).lower() != str(value).lower()]


def init_project(root: Path, name: str) -> None:
    """Make pipelines/<name>/ its own DVC project inside the git repository, if it is not one."""
    from dvc.config import Config
    from dvc.exceptions import DvcException
    from dvc.repo import Repo

    folder = root / "pipelines" / name
    if not folder.is_dir():
        raise RoboError(f"pipelines/{name}/ does not exist: write its params.yaml first with "
                        f"`robo compose +experiment={name}_cpu -o pipelines/{name}/params.yaml`")
    if not (folder / ".dvc").is_dir():
        try:
            Repo.init(str(folder), subdir=True).close()
        except DvcException as exc:
            raise RoboError(f"pipelines/{name}: dvc init --subdir failed ({exc})") from None
    config = Config(dvc_dir=str(folder / ".dvc"), validate=False)
    with config.edit("repo") as conf:
        for section, keys in DVC_CONFIG.items():
            conf.setdefault(section, {}).update({k: str(v).lower() if isinstance(v, bool) else v
                                                 for k, v in keys.items()})
