"""Per-task DVC pipelines (pipelines/<name>/dvc.yaml) derived from the default dvc.yaml.

A per-task pipeline runs the same stages from the project root on its own composed parameter
file, pipelines/<name>/params.yaml (`robo compose +experiment=... -o` writes it); only that
differs, so it is generated rather than copied by hand: `robo pipeline pick_place`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

# Outputs only some tasks write: eval draws the top-view overlay for `obstacle` alone.
TASK_OUTS = {"overlay.png": {"obstacle"}}


def derive(default: dict[str, Any], name: str, env: str | None = None) -> dict[str, Any]:
    params = f"pipelines/{name}/params.yaml"
    out: dict[str, Any] = {"stages": {}}
    for stage, spec in default["stages"].items():
        spec = yaml.safe_load(yaml.safe_dump(spec))  # deep copy
        body = spec.get("do", spec)
        body["wdir"] = "../.."
        body["cmd"] = body["cmd"].replace("--params params.yaml", f"--params {params}")
        if "params" in body:
            body["params"] = [{params: body["params"]}]
        if env is not None and "outs" in body:
            body["outs"] = [o for o in body["outs"] if _written_by(o, env)]
        out["stages"][stage] = spec
    return out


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
              f"# Parameters: pipelines/{name}/params.yaml (`robo compose +experiment={name}_cpu "
              f"-o pipelines/{name}/params.yaml`).\n")
    return header + yaml.safe_dump(derive(default, name, env), sort_keys=False, width=100)
