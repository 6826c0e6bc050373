"""A checkpoint's loss on datasets it did or did not train on, with each window's own instruction,
another episode's, and none: far lower on its own demos than on fresh ones means it memorised them;
no gap between its own instruction and another's means the instruction does not help it predict
the actions.

    .venv/bin/python benchmarks/heldout_loss.py --checkpoint runs/x/checkpoints/vla_s0 \
        --dataset pipelines/language/data/dataset --dataset pipelines/fresh/data/dataset [--batches 16] \
        [--episodes 90:360]

The figure is the trainer's validation loss (robo.train.validation.Validator, train.val_episodes):
the same windows and noise for each row, on the weights the checkpoint holds.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def another(tasks: list[str]) -> list[str]:
    """Each window gets the instruction of the next window in the batch that has a different one
    (its own if none has)."""
    out = []
    for i, task in enumerate(tasks):
        others = [t for t in tasks[i + 1:] + tasks[:i] if t != task]
        out.append(others[0] if others else task)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--dataset", type=Path, action="append", required=True, help="a LeRobot folder (repeatable)")
    ap.add_argument("--episodes", help="START:STOP, the episodes of each dataset to use (default: all)")
    ap.add_argument("--batches", type=int, default=16)
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()

    import torch

    from robo.config.compose import preset
    from robo.train.checkpoint import load_policy
    from robo.train.data import read_meta, windowed_dataset
    from robo.train.validation import Validator

    torch.set_num_threads(args.threads)
    policy = load_policy(args.checkpoint)
    loader = preset("train").loader
    print(f"{args.checkpoint}: loss over {args.batches} batches of {args.batch_size} windows")
    print("| dataset | episodes | own instruction | another episode's | none |\n|---|---:|---:|---:|---:|")
    for root in args.dataset:
        fps, features, _ = read_meta(root)
        data = windowed_dataset(root, policy.config.delta_timestamps(fps, features),
                                image_size=policy.config.image_size(), loader=loader)
        episodes = range(data.meta.total_episodes)
        if args.episodes:
            start, _, stop = args.episodes.partition(":")
            episodes = episodes[int(start or 0): int(stop) if stop else None]
            data = data.subset(list(episodes))
        check = Validator(data, loader, args.batch_size, args.batches)
        own = check.loss(policy, lambda batch: batch, policy.device)
        other = check.loss(policy, lambda batch: {**batch, "task": another(batch["task"])}, policy.device)
        blank = check.loss(policy, lambda batch: {**batch, "task": [""] * len(batch["task"])}, policy.device)
        print(f"| {root} | {episodes.start}-{episodes.stop - 1} | {own:.4f} | {other:.4f} | {blank:.4f} |")


if __name__ == "__main__":
    main()
