"""Schemas shared by the robots and the `calibrate` node (light: no mujoco import)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from robo.config.schema import Invalid, Schema, param

ID = re.compile(r"[A-Za-z0-9_.-]+")


@dataclass
class RobotConfig(Schema):
    name: str = param("the robot kind (its package under robo/robot/)")
    id: str = param("robot id: names its calibration file; each id is a different unit")

    def check(self) -> None:
        # the id names a file under paths.calibration: no separators, no '..'
        if not ID.fullmatch(self.id) or set(self.id) == {"."}:
            raise Invalid("id", "use letters, digits and _ . - only (it names the calibration file)")

    def build(self, env: Any, calibration_dir: str) -> Any:
        """The robot (see robo/robot/base.py); a simulated one drives the task `env`."""
        raise NotImplementedError(f"{type(self).__name__} does not say how to build its robot")


@dataclass
class CalibrateConfig(Schema):
    overwrite: bool = param("recalibrate even if paths.calibration/<robot.id>.json exists")
    min_range_ticks: int = param("a joint moving fewer encoder ticks between its limits is an error (stuck)",
                                 min=1)
    sweep_seconds: float = param("longest push of one joint towards one limit (sim seconds)", min=0.01)
