"""The `calibrate` stage's work: connect the robot, run its procedure, write the file."""

from __future__ import annotations

from robo.console import console


def calibrate(cfg) -> dict:
    from robo.robot import make_robot
    from robo.env import make_env

    env_cfg = cfg.env
    env = make_env(env_cfg) if not list(env_cfg.cameras) else make_env(_without_cameras(env_cfg))
    robot = make_robot(cfg.robot, env, str(cfg.paths.calibration))
    robot.connect()
    try:
        if robot.is_calibrated and not cfg.calibrate.overwrite:
            console.print(f"{robot.calibration_file}: kept (calibrate.overwrite=false)")
            return {"motors": len(robot.motor_names), "recalibrated": False}
        doc = robot.calibrate(min_range_ticks=int(cfg.calibrate.min_range_ticks),
                              sweep_seconds=float(cfg.calibrate.sweep_seconds))
    finally:
        robot.disconnect()
        env.close()
    spans = [m["range_max"] - m["range_min"] for m in doc["motors"].values()]
    console.print(f"wrote {robot.calibration_file}")
    return {"motors": len(spans), "min_range_ticks": min(spans), "max_range_ticks": max(spans),
            "inverted_motors": sum(m["drive_mode"] for m in doc["motors"].values()),
            "recalibrated": True}


def _without_cameras(env_cfg):
    """Calibration reads encoders only: skip the renderers (GL contexts are slow to create)."""
    from omegaconf import OmegaConf

    c = OmegaConf.to_container(env_cfg, resolve=True)
    c["cameras"] = []
    return OmegaConf.create(c)
