"""Helpers shared by the test folders: a throwaway copy of the project, the real CLI."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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


def robo(*args: str, cwd: Path, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the real `robo` CLI in a subprocess; returns the completed process (text output)."""
    full_env = {**os.environ, **(env or {})}
    full_env.pop("ROBO_PROJECT", None)
    return subprocess.run(
        [sys.executable, "-m", "robo", *args], cwd=cwd, env=full_env, capture_output=True,
        text=True, timeout=timeout,
    )
