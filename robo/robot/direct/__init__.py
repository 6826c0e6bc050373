"""direct: the task's own actuators, commanded in its own action space (no servo bus, nothing to
calibrate). For the outside benchmarks (ALOHA's 14 joint targets, Meta-World's end-effector
deltas), whose actions are the ones their papers report."""

from __future__ import annotations

from dataclasses import dataclass

from robo.robot.config import RobotConfig


@dataclass
class DirectRobotConfig(RobotConfig):
    def build(self, env, calibration_dir):
        from robo.robot.direct.robot import DirectRobot

        return DirectRobot(self, env, calibration_dir)


CONFIG = DirectRobotConfig
