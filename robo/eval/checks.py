"""Checks that a checkpoint folder is complete and fits the task before any rollout."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from robo.errors import RoboError


def check_checkpoint(directory: Path) -> dict[str, Any]:
    """The checkpoint's config; RoboError naming the missing file (config, stats or weights)."""
    from robo.train.checkpoint import MODEL, latest, read_config, read_stats

    directory = latest(directory)
    if not directory.is_dir():
        raise RoboError(f"checkpoint folder {directory} not found: run `robo train` first")
    config = read_config(directory)
    read_stats(directory)
    if not (directory / MODEL).is_file():
        raise RoboError(f"{directory / MODEL} not found: the checkpoint has no weights")
    return config


def check_task(config: dict[str, Any], env: Any, directory: Path) -> None:
    """RoboError naming the first feature the policy reads that the task lacks or shapes differently."""
    from robo.train.checkpoint import check_features

    try:
        check_features(config["features"], env.features)
    except RoboError as exc:
        raise RoboError(f"{directory} does not fit task '{env.cfg.name}': {exc}") from None
    fps = config.get("fps")
    if fps is not None and int(fps) != int(env.fps):
        raise RoboError(f"{directory} was trained at {fps} fps but task '{env.cfg.name}' runs at {env.fps} fps")


def load_checked(directory: Path, env: Any, device: str = "cpu") -> Any:
    """The policy of a checkpoint, after checking it against the task."""
    from robo.train.checkpoint import load_policy

    config = check_checkpoint(directory)
    check_task(config, env, directory)
    return load_policy(directory, device)
