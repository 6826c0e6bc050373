"""Simulated tasks (MuJoCo, gymnasium Env API) with their scripted experts, one package each
(`robo/env/<task>/`), chosen by `env.name` and imported lazily.

`make_env(cfg.env)` builds a task; mujoco is imported only then, so importing this package
stays cheap. Shared parts: `base` (MujocoTask), `config` (TaskConfig), `render`, `ik`.
"""

from __future__ import annotations

from typing import Any

from robo.registry import Registry

ENVS = Registry("env", __name__)


def make_env(cfg: Any, fast_visual: bool = True):
    """The gymnasium Env of an env node (validated node or schema instance; `name` picks the task)."""
    from robo.config.validate import plugin_config

    return plugin_config("env", cfg).build(fast_visual=fast_visual)
