"""The `calibrate` stage's work: connect the robot, run its procedure, write the file."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from robo.console import console
from robo.env.config import TaskConfig
from robo.robot.config import CalibrateConfig, RobotConfig


def calibrate(robot: RobotConfig, env: TaskConfig, options: CalibrateConfig, calibration_dir: str | Path) -> dict:
    """Calibrate `robot` (driving task `env` when simulated) into calibration_dir/<robot.id>.json."""
    from robo.env import make_env
    from robo.robot import make_robot

    # Calibration reads encoders only: no renderers (GL contexts are slow to create).
    task = make_env(dataclasses.replace(env, cameras=[]))
    arm = make_robot(robot, task, str(calibration_dir))
    arm.connect()
    try:
        if arm.is_calibrated and not options.overwrite:
            console.print(f"{arm.calibration_file}: kept (calibrate.overwrite=false)")
            return {"motors": len(arm.motor_names), "recalibrated": False}
        doc = arm.calibrate(min_range_ticks=options.min_range_ticks, sweep_seconds=options.sweep_seconds)
    finally:
        arm.disconnect()
        task.close()
    spans = [m["range_max"] - m["range_min"] for m in doc["motors"].values()]
    console.print(f"wrote {arm.calibration_file}")
    if not spans:  # robot=direct: the env's own actuators, no motor to calibrate
        return {"motors": 0, "recalibrated": True}
    return {"motors": len(spans), "min_range_ticks": min(spans), "max_range_ticks": max(spans),
            "inverted_motors": sum(m["drive_mode"] for m in doc["motors"].values()),
            "recalibrated": True}
