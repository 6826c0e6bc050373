"""robo calibrate robot.id=sim_arm_0 env=pick_place

Calibrates the robot's servos (sim: homing at the middle of each joint's range, then a sweep of
each joint to both limits) and writes paths.calibration/<robot.id>.json. Implausible results
(a joint that did not move, a range of a few ticks) are errors.
"""

from robo.robot.config import CalibrateConfig
from robo.stage import Stage

stage = Stage(
    name="calibrate",
    help="Calibrate the robot's motors (homing offsets, drive modes, ranges) into paths.calibration/<robot.id>.json.",
    params=["env", "robot", "calibrate"],
    outputs=["calibration"],
    config=CalibrateConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo.config import typed
    from robo.robot.calibrate import calibrate

    return calibrate(typed(cfg.robot), typed(cfg.env), typed(cfg.calibrate), cfg.paths.calibration)
