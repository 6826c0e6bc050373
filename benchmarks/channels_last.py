"""Camera-encoder training steps in the plain (NCHW) and channels-last (NHWC) layouts, which
`train.channels_last` chooses between.

    .venv/bin/python benchmarks/channels_last.py [--threads 2] [--batch 64] [--size 96] [--runs 7]

robo's ResNet backbone in ResNet-18's shape (widths 64-512, two blocks a stage) with each norm, one
forward, backward and fused AdamW step on a fixed batch; the layouts' steps interleaved in one
process so drift hits them alike; median of --runs steps after one untimed. `weights` is what the
trainer does (the 4-D weights channels-last, the input as the loader gives it); `weights+input` also
lays the input out channels-last.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robo.policy.config import VisionConfig
from robo.policy.vision import ResNetBackbone

LAYOUTS = ("plain", "weights", "weights+input")


def make_step(norm: str, layout: str, batch: int, size: int):
    cfg = VisionConfig(channels=[64, 128, 256, 512], blocks=2, norm=norm, maxpool=True, keypoints=32,
                       feature_dim=64, resize=None, crop=None, pretrained=None)
    torch.manual_seed(0)
    model, x = ResNetBackbone(cfg), torch.randn(batch, 3, size, size)
    if layout != "plain":
        model = model.to(memory_format=torch.channels_last)
    if layout == "weights+input":
        x = x.contiguous(memory_format=torch.channels_last)
    optimizer = torch.optim.AdamW(model.parameters(), fused=True)

    def step() -> None:
        model(x).square().mean().backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)

    step()  # the first step allocates
    return step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"ResNet-18-shaped backbone, batch {args.batch} at {args.size}x{args.size}, {args.threads} threads, "
          f"median of {args.runs} steps (ms)")
    print(f"{'norm':<8}" + "".join(f"{name:>15}" for name in LAYOUTS) + f"{'plain / weights':>17}")
    for norm in ("batch", "group", "frozen"):
        steps = {layout: make_step(norm, layout, args.batch, args.size) for layout in LAYOUTS}
        times: dict[str, list[float]] = {layout: [] for layout in LAYOUTS}
        for _ in range(args.runs):
            for layout, step in steps.items():
                start = time.perf_counter()
                step()
                times[layout].append(time.perf_counter() - start)
        ms = {layout: 1000 * statistics.median(t) for layout, t in times.items()}
        print(f"{norm:<8}" + "".join(f"{ms[name]:>15.0f}" for name in LAYOUTS)
              + f"{ms['plain'] / ms['weights']:>16.2f}x", flush=True)


if __name__ == "__main__":
    main()
