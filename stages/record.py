"""robo record env=obstacle record.episodes=5

Records demonstrations in simulation into a LeRobot v3.0 dataset folder (paths.raw_dataset):
the robot (calibrated first: `robo calibrate`) driven by the teleop source (`scripted` expert or
`replay` of a dataset). record.episodes is the number of episodes THIS run adds: a new dataset
gets that many; with record.resume=true they are appended after the existing ones.
"""

from robo.dataset.config import RecordConfig
from robo.stage import Stage

stage = Stage(
    name="record",
    help=("Record demonstrations in simulation into a LeRobot v3.0 dataset. record.episodes=N "
          "records N episodes; with record.resume=true it appends N MORE to the existing dataset."),
    params=["env", "robot", "teleop", "record"],
    outputs=["raw_dataset"],
    inputs=["calibration"],
    config=RecordConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo.config import typed
    from robo.dataset.record import record

    return record(typed(cfg.env), typed(cfg.robot), typed(cfg.teleop), typed(cfg.record),
                  dataset=cfg.paths.raw_dataset, calibration_dir=cfg.paths.calibration)
