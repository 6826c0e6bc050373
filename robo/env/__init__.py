"""Simulated tasks (MuJoCo, gymnasium Env API), scripted experts and the recording loop.

`make_env(cfg.env)` builds a task; mujoco is imported only then, so importing this package
stays cheap. MUJOCO_GL defaults to egl (headless software rendering).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")  # see robo/env/render.py

_TASKS = {
    "obstacle": "robo.env.obstacle:ObstacleEnv",
    "pick_place": "robo.env.pick_place:PickPlaceEnv",
}


def task_names() -> list[str]:
    return sorted(_TASKS)


def make_env(cfg, fast_visual: bool = True):
    """The gymnasium Env of config node `cfg` (its `name` picks the task)."""
    from robo.registry import Registry

    cls = Registry("env", _TASKS).get(str(cfg.name))
    return cls(cfg, fast_visual=fast_visual)
