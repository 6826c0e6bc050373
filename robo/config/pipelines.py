"""Per-task DVC pipelines (pipelines/<name>/dvc.yaml) derived from the default dvc.yaml.

A per-task pipeline runs the same stages from the project root on its own composed parameter
file, pipelines/<name>/params.yaml (`robo compose +experiment=... -o` writes it); only that
differs, so it is generated rather than copied by hand: `robo pipeline pick_place`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def derive(default: dict[str, Any], name: str) -> dict[str, Any]:
    params = f"pipelines/{name}/params.yaml"
    out: dict[str, Any] = {"stages": {}}
    for stage, spec in default["stages"].items():
        spec = yaml.safe_load(yaml.safe_dump(spec))  # deep copy
        body = spec.get("do", spec)
        body["wdir"] = "../.."
        body["cmd"] = body["cmd"].replace("--params params.yaml", f"--params {params}")
        if "params" in body:
            body["params"] = [{params: body["params"]}]
        out["stages"][stage] = spec
    return out


def render(root: Path, name: str) -> str:
    default = yaml.safe_load((root / "dvc.yaml").read_text())
    header = (f"# Generated from the top-level dvc.yaml by `robo pipeline {name}`; do not edit by hand.\n"
              f"# Parameters: pipelines/{name}/params.yaml (`robo compose +experiment={name}_cpu "
              f"-o pipelines/{name}/params.yaml`).\n")
    return header + yaml.safe_dump(derive(default, name), sort_keys=False, width=100)
