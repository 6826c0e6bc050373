"""robo train policy=diffusion train.steps=2000

Trains a policy (bc, act, diffusion, flow) on the dataset at paths.dataset and writes a
checkpoint folder at paths.checkpoint (safetensors weights and stats, JSON config, dataset
fingerprint, step), and its figures at paths.training: metrics.json (DVC metrics) and loss.tsv
(DVC plot), small files that git tracks. `train.resume=true` continues from that checkpoint.
"""

from robo.stage import Stage
from robo.train.config import TrainConfig

stage = Stage(
    name="train",
    help="Train a policy (bc, act, diffusion, flow) on the dataset; writes a checkpoint folder.",
    params=["policy", "train"],
    outputs=["checkpoint", "training"],
    inputs=["dataset"],
    config=TrainConfig,
)


@stage.run
def run(cfg) -> dict:
    from pathlib import Path

    from robo.config import typed
    from robo.train.trainer import train

    options = typed(cfg.train)
    out = cfg.paths.checkpoint
    figures = train(typed(cfg.policy), options, dataset=cfg.paths.dataset, checkpoint=out,
                    metrics_file=Path(cfg.paths.training) / "metrics.json",
                    curve_file=Path(cfg.paths.training) / "loss.tsv")
    return {k: (round(v, 5) if isinstance(v, float) else v) for k, v in figures.items()}
