"""Robots behind one interface; `sim` drives a MuJoCo arm through a simulated motor bus.

Real-hardware robots (e.g. an SO-100 on a Feetech bus) plug in behind `Robot` and register
here; none is implemented yet.
"""

from __future__ import annotations

_ROBOTS = {"sim": "robo.robot.sim:SimRobot"}


def make_robot(cfg, env=None, calibration_dir: str = "data/calibration"):
    """The robot of config node `cfg` (its `name` picks the kind). `sim` needs the task env."""
    from robo.registry import Registry

    cls = Registry("robot", _ROBOTS).get(str(cfg.name))
    return cls(cfg, env, calibration_dir)
