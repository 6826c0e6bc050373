"""Where and when a result was made: the commit, the date and the machine. `robo report` writes it
beside its table (run.json), so a committed figure says which run produced it."""

from __future__ import annotations

import os
import platform
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return None


def machine() -> dict[str, Any]:
    """The CPU, its cores, the memory and the GPUs torch sees."""
    gpus: list[str] = []
    try:
        import torch

        gpus = [torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count())]
    except Exception:  # noqa: BLE001 - no torch, or no driver: no GPU to name
        pass
    return {"cpu": _cpu_model(), "cores": os.cpu_count(), "memory_gib": _memory_gib(), "gpus": gpus,
            "platform": platform.platform()}


# what a pipeline's own run changes in the tree: not a change to what it ran
OUTPUTS = (":!reports", ":!pipelines/*/reports", ":!dvc.lock", ":!pipelines/*/dvc.lock")


def git_commit(root: Path) -> str:
    """HEAD, with -dirty when tracked files other than the pipelines' outputs differ from it."""
    import subprocess

    def git(*args: str) -> str:
        out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else ""

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "-uno", "--", ".", *OUTPUTS) if commit else ""
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return (commit or "unknown") + ("-dirty" if dirty else "")


def record(root: Path) -> dict[str, Any]:
    """The run's provenance: the project's commit (-dirty: code or config not committed), the UTC time,
    the machine, the versions."""
    versions = {}
    for dist in ("torch", "mujoco", "robo"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    return {"commit": git_commit(root), "date": datetime.now(UTC).isoformat(timespec="seconds"),
            "machine": machine(), "python": platform.python_version(), "versions": versions}
