"""sim: the task's simulated arm behind a simulated servo bus (12-bit STS3215-like encoders)."""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import param
from robo.robot.config import RobotConfig


@dataclass
class SimRobotConfig(RobotConfig):
    stuck_motors: list[str] = param("fault injection: motors whose encoder reading is frozen (e.g. [elbow])")

    def build(self, env, calibration_dir):
        from robo.robot.sim.robot import SimRobot

        return SimRobot(self, env, calibration_dir)


CONFIG = SimRobotConfig
