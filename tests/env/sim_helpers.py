"""Helpers of the sim tests: configs composed from conf/ with throwaway paths."""

from __future__ import annotations

from pathlib import Path

import robo.env  # noqa: F401  (sets MUJOCO_GL=egl before mujoco loads)

ROOT = Path(__file__).resolve().parents[2]


def make_cfg(tmp: Path, *overrides: str):
    """The validated composed config with calibration and dataset paths under `tmp`."""
    from robo.config.compose import compose
    from robo.config.validate import validate

    base = [f"paths.calibration={tmp / 'cal'}", f"paths.raw_dataset={tmp / 'raw'}",
            "tracking.enabled=false"]
    return validate(compose([*base, *overrides], root=ROOT))


def copy_project(dest: Path) -> Path:
    """A throwaway project: this project's conf/ (artefacts then land under `dest`)."""
    import shutil

    dest.mkdir(parents=True, exist_ok=True)
    shutil.copytree(ROOT / "conf", dest / "conf")
    return dest


def robo_cmd(*args: str) -> list[str]:
    import sys

    return [sys.executable, "-m", "robo", *args]


def run_robo(*args: str, cwd: Path, timeout: float = 300):
    """Run the real CLI in `cwd`; returns the completed process (text output)."""
    import os
    import subprocess

    env = {k: v for k, v in os.environ.items() if k != "ROBO_PROJECT"}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(robo_cmd(*args), cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
