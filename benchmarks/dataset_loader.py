"""Training-loader throughput: samples/s (median of repeats) and peak RSS.

    .venv/bin/python benchmarks/dataset_loader.py [--root DIR] [--samples 3000] [--repeats 5]

The dataset is the issue's: 10 episodes x 150 frames, two 96x96 cameras (libsvtav1), windows
of 2 observation frames (state + both cameras) and 16 actions; also state-only windows.
`--impl lerobot` runs LeRobot's own LeRobotDataset (PyAV backend) on the same folder, from a
venv where `lerobot` is importable (never installed in robo's).
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

FPS = 30
CAMS = ("observation.images.top", "observation.images.wrist")


def rss_mib() -> float:
    """Current resident set size (VmRSS), MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def windows(images: bool) -> dict:
    obs = [-1 / FPS, 0.0]
    d = {"observation.state": obs, "action": [k / FPS for k in range(16)]}
    if images:
        d.update({c: obs for c in CAMS})
    return d


def make(root: Path, cameras: tuple[str, ...] = ("top", "wrist")) -> None:
    from robo.dataset.synthetic import make_dataset

    if not (root / "meta" / "info.json").exists():
        t = time.perf_counter()
        make_dataset(root, episodes=10, frames=150, size=96, fps=FPS, cameras=cameras)
        print(f"wrote {root} in {time.perf_counter() - t:.1f} s")


def build(impl: str, root: Path, images: bool, cache: Path, disk: bool):
    if impl == "robo":
        from robo.dataset.loader import WindowedDataset

        return WindowedDataset(root, windows(images), cache_dir=cache, video_keys=None if images else [],
                               in_memory=False if disk else None)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("local/bench", root=root, delta_timestamps=windows(images), video_backend="pyav")


def rate(ds, n: int, seed: int) -> float:
    idx = np.random.default_rng(seed).integers(0, len(ds), n).tolist()
    t = time.perf_counter()
    for i in idx:
        ds[i]
    return n / (time.perf_counter() - t)


def batch_rate(ds, n: int, seed: int, batch_size: int = 64, vectorised: bool = False) -> float:
    """Samples/s through a DataLoader in this process (num_workers=0), collate included;
    `vectorised`: robo's make_loader (whole batches gathered by ds.batch)."""
    import torch

    g = torch.Generator().manual_seed(seed)
    if vectorised:
        from robo.dataset.loader import make_loader

        loader = make_loader(ds, batch_size, generator=g)
    else:
        loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=True, generator=g)
    done, t = 0, time.perf_counter()
    for batch in loader:
        done += len(batch["index"])
        if done >= n:
            break
    return done / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", type=Path, default=None)
    ap.add_argument("--impl", choices=["robo", "lerobot"], default="robo")
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--state-only", action="store_true", help="only the state-only configuration")
    ap.add_argument("--disk-cache", action="store_true", help="robo: memory-mapped .npy frame cache, not RAM")
    args = ap.parse_args()
    tmp = tempfile.TemporaryDirectory(prefix="robo-bench-")
    root = args.root or Path(tmp.name) / "ds"
    make(root)
    # State-only windows also run on a camera-less copy: LeRobot always decodes the current
    # frame of every camera, so only a dataset without videos compares like for like.
    state_root = root.with_name(root.name + "-state")
    make(state_root, cameras=())
    import torch  # count the framework in the baseline RSS, not in the loader

    base = rss_mib()
    cache = Path(tmp.name) / "cache"
    configs = [("images", True, root), ("state-only", False, root),
               ("state-only, dataset without cameras", False, state_root)]
    if args.state_only:
        configs = configs[1:]
    for name, images, root in configs:
        t = time.perf_counter()
        ds = build(args.impl, root, images, cache, args.disk_cache)
        setup = time.perf_counter() - t
        ds[0]
        n = args.samples
        if args.impl == "robo" and not images:
            n = args.samples * 10
        rates = [rate(ds, n, seed) for seed in range(args.repeats)]
        extra = ""
        if hasattr(ds, "cache_bytes"):
            extra = f", frame cache {ds.cache_bytes / 2**20:.0f} MiB {'in RAM' if ds.in_memory else 'memmap'}"
        extra += f", RSS +{rss_mib() - base:.0f} MiB over imports"
        print(f"{args.impl} {name}: median {statistics.median(rates):,.0f} samples/s "
              f"(runs {', '.join(f'{r:,.0f}' for r in rates)}; {n} random samples each; setup {setup:.1f} s{extra})")
        if args.impl == "robo":
            b = [batch_rate(ds, n, seed) for seed in range(args.repeats)]
            v = [batch_rate(ds, n, seed, vectorised=True) for seed in range(args.repeats)]
            print(f"{args.impl} {name} in batches of 64 (num_workers=0): DataLoader + default collate "
                  f"{statistics.median(b):,.0f} samples/s, make_loader {statistics.median(v):,.0f} samples/s "
                  f"(torch threads: {torch.get_num_threads()})")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"RSS after imports {base:.0f} MiB; peak RSS {peak:.0f} MiB"
          " (includes writing the dataset when --root had none)")


if __name__ == "__main__":
    main()
