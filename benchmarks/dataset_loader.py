"""Training-loader throughput: samples/s (median of repeats) and peak RSS.

    .venv/bin/python benchmarks/dataset_loader.py [--root DIR] [--samples 3000] [--repeats 5]
    .venv/bin/python benchmarks/dataset_loader.py --size 480x640 [--train-size 96x96] --root /tmp/ds480 \
        [--lerobot-python /tmp/lrvenv/bin/python]

Without --size the dataset is 10 episodes x 150 frames, two 96x96 cameras (libsvtav1), windows
of 2 observation frames (state + both cameras) and 16 actions; also state-only windows.
`--impl lerobot` runs LeRobot's own LeRobotDataset (PyAV backend) on the same folder, from a
venv where `lerobot` is importable (never installed in robo's).

With --size (real camera resolutions): 50 episodes x 300 frames, two cameras at that size,
the same windows, read the way `robo train` reads them (robo.train.data.train_batches, batch 64)
at the policy's --train-size: the frame cache (decoded once, scaled while decoding) and
streaming (train.loader.mode=stream, no cache), each in its own process for a clean peak RSS,
and LeRobot's loader in the same run when --lerobot-python names a venv that has it.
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


def _size(text: str) -> tuple[int, int]:
    h, w = text.lower().split("x")
    return int(h), int(w)


def folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in Path(path).rglob("*") if p.is_file())


def child(kind: str, root: Path, train_size: tuple[int, int], samples: int, repeats: int, workers: int | None) -> None:
    """One configuration in this process; prints one JSON line."""
    import json

    import torch

    base = rss_mib()
    out: dict = {"kind": kind, "dataset_bytes": folder_bytes(root)}
    with tempfile.TemporaryDirectory(prefix="robo-bench-cache-") as cache:
        t = time.perf_counter()
        if kind == "lerobot":
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            ds = LeRobotDataset("local/bench", root=root, delta_timestamps=windows(True), video_backend="pyav")
            ds[0]
            out["setup_s"] = time.perf_counter() - t
            out["rates"] = [rate(ds, samples, seed) for seed in range(repeats)]
        else:
            from robo.train.config import LoaderConfig
            from robo.train.data import train_batches, windowed_dataset

            loader = LoaderConfig(mode=kind, cache_gb=None, workers=workers, segment_frames=32, shuffle_segments=32)
            ds = windowed_dataset(root, windows(True), image_size=train_size, loader=loader, cache_dir=Path(cache))
            batch = 64
            steps = -(-samples // batch)

            def run(seed: int) -> float:
                it = iter(train_batches(ds, loader, batch_size=batch, seed=seed, start_step=0, end_step=steps + 1))
                next(it)  # the first batch pays for the first chunk's decoding
                start = time.perf_counter()
                n = sum(len(b["index"]) for b in it)
                return n / (time.perf_counter() - start)

            first = iter(train_batches(ds, loader, batch_size=batch, seed=99, start_step=0, end_step=1))
            next(first)
            out["setup_s"] = time.perf_counter() - t  # open, build the cache or the segments, first batch
            out["rates"] = [run(seed) for seed in range(repeats)]
            out["cache_bytes"] = folder_bytes(Path(cache))
            out["image_shape"] = list(ds.frame_shape(ds.video_keys[0]))
            if kind == "cache":
                out["item_rates"] = [rate(ds, samples, seed) for seed in range(repeats)]
        out["threads"] = torch.get_num_threads()
    out["rss_base_mib"] = base
    out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("RESULT " + json.dumps(out), flush=True)


def scale(args) -> None:
    """The --size benchmark: writes the dataset if needed, then one child process per loader."""
    import json
    import subprocess

    from robo.dataset.synthetic import make_dataset

    root = args.root or Path(tempfile.mkdtemp(prefix="robo-bench-")) / "ds"
    size = _size(args.size)
    if not (root / "meta" / "info.json").exists():
        t = time.perf_counter()
        make_dataset(root, episodes=args.episodes, frames=args.frames, size=size, fps=FPS, cameras=("top", "wrist"))
        print(f"wrote {root} in {time.perf_counter() - t:.0f} s")
    kinds = [("cache", sys.executable, args.samples, args.workers)]
    kinds += [("stream", sys.executable, args.samples, w) for w in args.stream_workers]
    if args.lerobot_python:
        kinds.append(("lerobot", args.lerobot_python, args.lerobot_samples, None))
    results = {}
    for kind, python, n, workers in kinds:
        cmd = [python, __file__, "--child", kind, "--root", str(root), "--train-size", args.train_size,
               "--samples", str(n), "--repeats", str(args.repeats)]
        if workers is not None:
            cmd += ["--workers", str(workers)]
        proc = subprocess.run(cmd, capture_output=True, text=True, env={**__import__("os").environ,
                                                                      "PYTHONPATH": str(Path(__file__).parents[1])})
        line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
        if proc.returncode or not line:
            print(f"{kind}: failed (exit {proc.returncode})\n{proc.stderr[-2000:]}")
            continue
        results[kind if workers is None else f"{kind}:{workers}"] = json.loads(line[-1][7:])
    data_mib = next(iter(results.values()))["dataset_bytes"] / 2**20 if results else 0
    print(f"dataset: {args.episodes} episodes x {args.frames} frames, 2 cameras at {args.size} (libsvtav1), "
          f"{data_mib:.0f} MiB on disk; windows 2 obs x 2 cams + 16 actions; robo at {args.train_size}, batch 64")
    lr = statistics.median(results["lerobot"]["rates"]) if "lerobot" in results else None
    print(f"{'loader':<22}{'samples/s':>11}{'x LeRobot':>10}{'setup s':>9}{'cache MiB':>10}{'peak RSS MiB':>13}  runs")
    for kind, r in results.items():
        med = statistics.median(r["rates"])
        mode, _, workers = kind.partition(":")
        name = {"cache": "robo frame cache", "stream": "robo streaming", "lerobot": "LeRobot 0.4 (PyAV)"}[mode]
        name += f", {workers} thread{'s' if workers != '1' else ''}" if workers else ""
        ratio = f"{med / lr:.1f}x" if lr else "-"
        print(f"{name:<22}{med:>11,.0f}{ratio:>10}{r['setup_s']:>9.1f}{r.get('cache_bytes', 0) / 2**20:>10.0f}"
              f"{r['peak_rss_mib']:>13.0f}  {', '.join(f'{x:,.0f}' for x in r['rates'])}")
        if "item_rates" in r:
            print(f"{'  (one sample at a time)':<22}{statistics.median(r['item_rates']):>11,.0f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default=None, help="HxW camera size: the real-resolution benchmark")
    ap.add_argument("--train-size", default="96x96", help="HxW the policy reads (policy.vision.resize)")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--workers", type=int, default=None, help="train.loader.workers (null: one per core)")
    ap.add_argument("--stream-workers", type=lambda t: [int(x) for x in t.split(",")], default=[1, 2],
                    help="decoding threads of the streaming runs, e.g. 1,2")
    ap.add_argument("--lerobot-python", default=None, help="python of a venv with lerobot, for the side-by-side")
    ap.add_argument("--lerobot-samples", type=int, default=300)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--root", type=Path, default=None)
    ap.add_argument("--impl", choices=["robo", "lerobot"], default="robo")
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--state-only", action="store_true", help="only the state-only configuration")
    ap.add_argument("--disk-cache", action="store_true", help="robo: memory-mapped .npy frame cache, not RAM")
    args = ap.parse_args()
    if args.child:
        return child(args.child, args.root, _size(args.train_size), args.samples, args.repeats, args.workers)
    if args.size:
        return scale(args)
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
