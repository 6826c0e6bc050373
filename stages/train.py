"""robo train policy=diffusion train.steps=2000

Trains a policy (bc, act, diffusion, flow) on the dataset at paths.dataset and writes a
checkpoint folder at paths.checkpoint (safetensors weights and stats, JSON config, dataset
fingerprint, step). Next to it: <checkpoint>_metrics.json (DVC metrics) and <checkpoint>_loss.tsv
(DVC plot). `train.resume=true` continues from that checkpoint.
"""

from robo.stage import Stage
from robo.train.config import TrainConfig

stage = Stage(
    name="train",
    help="Train a policy (bc, act, diffusion, flow) on the dataset; writes a checkpoint folder.",
    params=["policy", "train"],
    outputs=["checkpoint"],
    config=TrainConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo.config import typed
    from robo.train.trainer import train

    options = typed(cfg.train)
    out = cfg.paths.checkpoint
    figures = train(typed(cfg.policy), options, dataset=cfg.paths.dataset, checkpoint=out,
                    metrics_file=options.metrics_file or f"{out}_metrics.json",
                    curve_file=options.curve_file or f"{out}_loss.tsv")
    return {k: (round(v, 5) if isinstance(v, float) else v) for k, v in figures.items()}
