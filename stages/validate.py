"""robo validate validate.dataset=data/raw

Checks a LeRobot v3.0 dataset without modifying it: info.json against the files, parquet
readable, contiguous index/frame_index, episode bounds, timestamps, decoded video frames,
NaN/Inf, calibrated joint limits (validate.calibration), task indices and stats. Writes a JSON
report to paths.validation (a DVC metric) and fails, naming episode/file/column, on any error.
"""

from robo.stage import Stage

stage = Stage(
    name="validate",
    help="Check a LeRobot v3.0 dataset (read-only); JSON report at paths.validation.",
    params=["validate", "env"],
)


def _motor_specs(cfg) -> dict | None:
    """(mid, ticks_per_unit) per motor from the task's robot description, if the sim is there."""
    try:
        from robo.robot.sim import motor_specs
        from robo.env import make_env
    except ImportError:
        return None
    env = make_env(cfg.env)
    try:
        return {s.name: (s.mid, s.ticks_per_unit) for s in motor_specs(env)}
    finally:
        getattr(env, "close", lambda: None)()


@stage.run
def run(cfg) -> dict:
    from pathlib import Path

    from robo import tracking
    from robo.console import console
    from robo.dataset import layout
    from robo.dataset.validate import load_calibration, raise_on_errors, render, validate_dataset

    v = cfg.validate
    limits = None
    if v.calibration:
        limits = load_calibration(v.calibration, _motor_specs(cfg), v.calibration_margin)
    report = validate_dataset(v.dataset, check_videos=v.check_videos, calibration=limits,
                              tolerance_s=v.tolerance_s, stats_rtol=v.stats_rtol)
    out = Path(cfg.paths.validation)
    out.parent.mkdir(parents=True, exist_ok=True)
    layout.write_json_atomic(out, report)
    tracking.log_artifact(str(out))
    for table in render(report):
        console.print(table)
    raise_on_errors(report)
    return {"episodes": report["episodes"], "frames": report["frames"],
            "errors": report["num_errors"], "warnings": report["num_warnings"]}
