"""Training throughput per policy, as the trainer sees it: samples/s and the share of step time
spent waiting for data.

    .venv/bin/python benchmarks/train_throughput.py [--experiment pick_place_cpu] [--steps 60]
        [--runs 3] [--threads 2] [--policies bc act diffusion flow] [--profile 6]

Composes the policy presets and the `train` node of a Hydra experiment (default: the pick_place
CPU preset, two 96x96 cameras), records a synthetic dataset of the same shape through the real
writer (10 episodes x 120 frames, h264), and runs `robo.train.trainer.fit` — the loop
`robo train` runs, on the batched loader — for a few steps per policy. Prints the median of
`--runs` runs; data wait = time the loop blocked on the next batch over the whole step time.
`--root DIR` trains on an existing dataset instead (e.g. the 480x640 one benchmarks/dataset_loader.py
--size writes), `--resize HxW` sets policy.vision.resize and `--loader stream` train.loader.mode. Any other Hydra
override follows `--set`, e.g. `--set policies.diffusion.n_obs_steps=1 'policies.diffusion.vision.crop=[84,84]'`.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import statistics
import tempfile
from pathlib import Path

import torch

from robo.config import compose, typed, validate
from robo.dataset.synthetic import make_dataset
from robo.train.data import read_meta, windowed_dataset
from robo.train.trainer import fit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="pick_place_cpu", help="conf/experiment preset ('' for the defaults)")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--workers", type=int, default=None, help="train.loader.workers (decoding threads)")
    ap.add_argument("--loader", choices=["auto", "cache", "stream"], default="auto", help="train.loader.mode")
    ap.add_argument("--policies", nargs="+", default=None, help="default: the preset's pipeline.policies")
    ap.add_argument("--root", type=Path, default=None, help="an existing dataset (default: a synthetic one)")
    ap.add_argument("--resize", default=None, help="HxW: policy.vision.resize")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", help="Hydra overrides of the preset")
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="then one more run per policy under torch's profiler: its N costliest ops (self CPU time)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = validate(compose(([f"+experiment={args.experiment}"] if args.experiment else []) + args.set))
    cams = tuple(cfg.env.cameras)
    options = dataclasses.replace(typed(cfg.train), steps=args.steps, warmup_steps=1, log_every=max(1, args.steps // 4),
                                  save_every=10**9, threads=args.threads)
    options = dataclasses.replace(options, loader=dataclasses.replace(options.loader, workers=args.workers,
                                                                      mode=args.loader))
    with tempfile.TemporaryDirectory() as tmp:
        root = args.root or make_dataset(Path(tmp) / "ds", episodes=10, frames=120, cameras=cams,
                                         size=cfg.env.image_size, dim=6, action_dim=6, codec="h264", motion="bimodal")
        fps, features, stats = read_meta(root)
        print(f"experiment={args.experiment or 'default'} cameras={list(cams) or 'none'} batch={options.batch_size} "
              f"steps={args.steps} runs={args.runs} threads={args.threads} loader={args.loader} workers={args.workers}")
        print(f"{'policy':<10} {'params':>8} {'samples/s':>10} {'step ms':>8} {'data wait':>10} {'wall s':>7}")
        for name in args.policies or list(cfg.pipeline.policies):
            policy = typed(cfg.policies[name])
            if args.resize:
                size = [int(v) for v in args.resize.lower().split("x")]
                policy = dataclasses.replace(policy, vision=dataclasses.replace(policy.vision, resize=size))
            data = windowed_dataset(root, policy.delta_timestamps(fps, features), image_size=policy.image_size(),
                                    loader=options.loader)
            runs = [fit(policy, options, data, features=features, stats=stats, fps=fps, out_dir=Path(tmp) / name,
                        show_progress=False) for _ in range(args.runs)]
            sps = statistics.median(r["samples_per_s"] for r in runs)
            wait = statistics.median(r["data_wait_share"] for r in runs)
            wall = statistics.median(r["train_wall_s"] for r in runs)  # with any compile time (train.compile)
            step_ms = 1000 * options.batch_size / sps
            print(f"{name:<10} {runs[0]['parameters'] / 1e6:>7.2f}M {sps:>10.1f} {step_ms:>8.1f} {100 * wait:>9.1f}% "
                  f"{wall:>7.1f}", flush=True)
            if args.profile:
                profile(functools.partial(fit, policy, options, data, features=features, stats=stats, fps=fps,
                                          out_dir=Path(tmp) / name, show_progress=False), args.profile)


def profile(run, top: int) -> None:
    """The trainer's own loop under torch.profiler: the costliest ops, each with its share of the run."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        run()
    ops = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in ops) or 1
    print("    " + ", ".join(f"{e.key.removeprefix('aten::')} {100 * e.self_cpu_time_total / total:.0f}%"
                             for e in ops[:top]), flush=True)


if __name__ == "__main__":
    main()
