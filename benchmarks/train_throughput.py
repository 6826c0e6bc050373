"""Training throughput per policy: samples/s and the share of step time spent waiting for data.

    .venv/bin/python benchmarks/train_throughput.py [--steps 40] [--batch-size 64] [--threads 2]
        [--cameras top] [--num-workers 0] [--policies bc act diffusion flow]

Records a small synthetic dataset through the real writer (state, optionally 96x96 cameras),
loads it with WindowedDataset and trains each default CPU config on the Lightning Trainer for a
few steps. Data wait = time between the end of one step and the start of the next (fetch +
collate + transfer) over the whole step time; the goal is under 10%.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

import torch

from robo.policy.config import POLICY_SCHEMAS
from robo.train.config import TrainConfig
from robo.train.data import read_meta, windowed_dataset
from robo.train.synthetic import write_dataset
from robo.train.trainer import fit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--num-workers", type=int, default=0)
    ap.add_argument("--cameras", nargs="*", default=[])
    ap.add_argument("--image-size", type=int, default=96)
    ap.add_argument("--policies", nargs="+", default=["bc", "act", "diffusion", "flow"])
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    with tempfile.TemporaryDirectory() as tmp:
        root = write_dataset(Path(tmp) / "ds", episodes=10, length=120, cameras=tuple(args.cameras),
                             image_size=args.image_size, state_dim=10, action_dim=7)
        fps, features, stats = read_meta(root)
        print(f"threads={args.threads} batch={args.batch_size} steps={args.steps} workers={args.num_workers} "
              f"cameras={args.cameras or 'none'}")
        print(f"{'policy':<10} {'params':>8} {'samples/s':>10} {'step ms':>8} {'data wait':>10}")
        for name in args.policies:
            cfg = POLICY_SCHEMAS[name]()
            dataset = windowed_dataset(root, cfg.delta_timestamps(fps, features))
            tcfg = TrainConfig(steps=args.steps, batch_size=args.batch_size, warmup_steps=1,
                               log_every=max(1, args.steps // 4), save_every=10**9, num_workers=args.num_workers,
                               deterministic=False)
            out = fit(cfg, tcfg, dataset, features=features, stats=stats, fps=fps, out_dir=Path(tmp) / name,
                      show_progress=False)
            # the first logging window includes warm-up (allocator, first batches): figures cover all
            sps = out["samples_per_s"]
            print(f"{name:<10} {out['parameters'] / 1e6:>7.2f}M {sps:>10.0f} {1000 * args.batch_size / sps:>8.1f} "
                  f"{100 * out['data_wait_share']:>9.1f}%")


if __name__ == "__main__":
    main()
