"""Where the robo project is: the folder holding conf/config.yaml (and dvc.yaml)."""

from __future__ import annotations

import os
from pathlib import Path

from robo.errors import RoboError

CONF_DIR = "conf"
CONFIG_NAME = "config"


def find_root(start: Path | None = None) -> Path:
    """The nearest folder at or above `start` (or $ROBO_PROJECT, or cwd) with conf/config.yaml."""
    env = os.environ.get("ROBO_PROJECT")
    here = Path(start or env or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        if (folder / CONF_DIR / f"{CONFIG_NAME}.yaml").is_file():
            return folder
    raise RoboError(
        f"no {CONF_DIR}/{CONFIG_NAME}.yaml at or above {here}: run robo inside a robo project "
        "(or set ROBO_PROJECT)"
    )


def conf_dir(root: Path | None = None) -> Path:
    return (root or find_root()) / CONF_DIR
