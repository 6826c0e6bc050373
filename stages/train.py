"""robo train policy=diffusion train.steps=2000

Trains a policy (bc, act, diffusion, flow) on the dataset at paths.dataset with the Lightning
Trainer and writes a checkpoint folder at paths.checkpoint (safetensors weights and stats, JSON
config, dataset fingerprint, step). Next to it: <checkpoint>_metrics.json (DVC metrics) and
<checkpoint>_loss.tsv (DVC plot). `train.resume=true` continues from that checkpoint.
"""

from robo.stage import Stage

stage = Stage(
    name="train",
    help="Train a policy (bc, act, diffusion, flow) on the dataset; writes a checkpoint folder.",
    params=["policy", "train"],
    outputs=["checkpoint"],
)


@stage.run
def run(cfg) -> dict:
    from robo.train.trainer import train_stage

    return train_stage(cfg)
