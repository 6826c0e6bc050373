"""robo validate validate.dataset=data/raw

Checks a LeRobot v3.0 dataset without modifying it: info.json against the files, parquet
readable, contiguous index/frame_index, episode bounds, timestamps, decoded video frames,
NaN/Inf, calibrated joint limits (validate.calibration), task indices and stats. Writes a JSON
report to paths.validation (a DVC metric) and fails, naming episode/file/column, on any error.
"""

from robo.dataset.config import ValidateConfig
from robo.stage import Stage

stage = Stage(
    name="validate",
    help="Check a LeRobot v3.0 dataset (read-only); JSON report at paths.validation.",
    params=["validate", "env"],
    outputs=["validation"],
    inputs=["raw_dataset", "calibration"],
    config=ValidateConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo import tracking
    from robo.config import typed
    from robo.dataset.validate import print_report, raise_on_errors, save_report, validate

    report = validate(typed(cfg.validate), typed(cfg.env))
    save_report(report, cfg.paths.validation)
    tracking.log_artifact(cfg.paths.validation)
    print_report(report)
    raise_on_errors(report)
    return {"episodes": report["episodes"], "frames": report["frames"],
            "errors": report["num_errors"], "warnings": report["num_warnings"]}
