"""Teleoperation sources for `robo record`, one package each (`robo/teleop/<name>/`), chosen by
`teleop.name`: `scripted` (the task's expert) and `replay` (the actions of an existing dataset).
A real leader arm or gamepad plugs in the same way, behind `act(obs) -> action`.
"""

from __future__ import annotations

from typing import Any

from robo.registry import Registry

TELEOPS = Registry("teleop", __name__)


def make_teleop(cfg: Any, env: Any, seed: int = 0):
    """The teleop source of a teleop node for task `env`; `seed` seeds a random expert."""
    from robo.config.validate import plugin_config

    return plugin_config("teleop", cfg).build(env, seed)
