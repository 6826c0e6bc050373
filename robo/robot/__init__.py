"""Robots behind one interface (`base.Robot`), one package each (`robo/robot/<kind>/`), chosen by
`robot.name`; `sim` drives a MuJoCo arm through a simulated motor bus.

Real hardware (e.g. an SO-100 on a Feetech bus) plugs in the same way, behind `Robot`.
"""

from __future__ import annotations

from typing import Any

from robo.registry import Registry

ROBOTS = Registry("robot", __name__)


def make_robot(cfg: Any, env: Any = None, calibration_dir: str = "data/calibration"):
    """The robot of a robot node; the `sim` robot needs the task env it drives."""
    from robo.config.validate import plugin_config

    return plugin_config("robot", cfg).build(env, calibration_dir)
