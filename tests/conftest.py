"""Shared fixtures: a throwaway copy of the project and a way to drive the real CLI."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MUJOCO_GL", "egl")


def copy_project(dest: Path) -> Path:
    """conf/, params.yaml, dvc.yaml and pipelines/ of this project in a fresh folder."""
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copytree(ROOT / "conf", dest / "conf")
    for name in ("params.yaml", "dvc.yaml"):
        if (ROOT / name).exists():
            shutil.copy(ROOT / name, dest / name)
    if (ROOT / "pipelines").is_dir():
        shutil.copytree(ROOT / "pipelines", dest / "pipelines")
    return dest


@pytest.fixture
def project(tmp_path: Path) -> Path:
    return copy_project(tmp_path / "project")


def robo(*args: str, cwd: Path, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the real `robo` CLI in a subprocess; returns the completed process (text output)."""
    full_env = {**os.environ, "ROBO_PROJECT": "", **(env or {})}
    full_env.pop("ROBO_PROJECT")
    return subprocess.run(
        [sys.executable, "-m", "robo", *args], cwd=cwd, env=full_env, capture_output=True,
        text=True, timeout=timeout,
    )
