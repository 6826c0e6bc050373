"""robo eval paths.checkpoint=data/checkpoints/diffusion eval.episodes=50

Rolls a checkpoint out in the task's simulator, driving the robot through the same interface as
record (the calibrated sim servo bus), on seeds disjoint from the recording seeds, in parallel
worker processes: success rate with a 95% Wilson interval, collision rate, return,
episode length and policy latency per chunk; MP4 rollouts and, for `obstacle`, a top-view PNG of
the expert demonstrations and the policy's paths. Writes paths.evaluation/metrics.json; with
eval.save_dataset=true also the rollouts as a LeRobot dataset at paths.rollouts.
"""

from robo.eval.config import EvalConfig
from robo.stage import Stage

stage = Stage(
    name="eval",
    help="Evaluate a checkpoint in MuJoCo: success (95% CI), collisions, latency, rollouts.",
    params=["eval", "env", "robot"],
    outputs=["evaluation"],
    inputs=["checkpoint", "dataset", "calibration"],
    config=EvalConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo.config import typed
    from robo.eval.evaluate import evaluate

    return evaluate(cfg.paths.checkpoint, typed(cfg.env), typed(cfg.robot), typed(cfg.eval),
                    dataset=cfg.paths.dataset, calibration_dir=cfg.paths.calibration, out=cfg.paths.evaluation,
                    rollouts=cfg.paths.rollouts)
