"""Writer throughput: frames/s with two 96x96 cameras, encoding included (median of repeats);
and with --long, whether the cost of saving an episode stays flat as a recording grows.

    .venv/bin/python benchmarks/dataset_writer.py [--episodes 5] [--frames 150] [--codec libsvtav1]
    .venv/bin/python benchmarks/dataset_writer.py --long [--long-episodes 500]

Default: frames/s from the first add_frame to close() (all videos encoded and committed),
add_frame latency (p50/p99, what a control loop sees), save_episode time and queue blocking.
--long: records pick_place episodes with both cameras through `robo record`'s own loop (the
scripted expert, rendering, the real writer) and times every save_episode call; prints the
median of the first and of the last 50 saves and their ratio (flat: <= 1.5), and the disk used.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def run(root: Path, episodes: int, frames: int, codec: str) -> dict:
    from robo.dataset.synthetic import features, frame
    from robo.dataset.writer import DatasetWriter

    cams = ("top", "wrist")
    rng = np.random.default_rng(0)
    data = [[frame(e, i, rng, cams, 96, 6) for i in range(frames)] for e in range(episodes)]
    lat, saves = [], []
    t0 = time.perf_counter()
    w = DatasetWriter.create(root, fps=30, features=features(cams, 96, 6), video_codec=codec)
    for e in range(episodes):
        for f in data[e]:
            t = time.perf_counter()
            w.add_frame(f, task="bench")
            lat.append(time.perf_counter() - t)
        t = time.perf_counter()
        w.save_episode({"ep": e})
        saves.append(time.perf_counter() - t)
    q = w.queue_state()
    w.close()
    total = time.perf_counter() - t0
    return {"fps": episodes * frames / total, "p50_us": np.percentile(lat, 50) * 1e6,
            "p99_us": np.percentile(lat, 99) * 1e6, "save_ms": statistics.median(saves) * 1e3,
            "blocked_s": q["blocked_s"]}


def long_recording(episodes: int, codec: str) -> None:
    import os
    import shutil

    os.environ.setdefault("MUJOCO_GL", "egl")
    from robo.config import compose, validate
    from robo.console import set_quiet
    from robo.dataset.writer import DatasetWriter
    from stages import stages

    set_quiet(True)
    saves: list[float] = []
    real = DatasetWriter.save_episode

    def timed(self, metadata=None):
        t = time.perf_counter()
        out = real(self, metadata)
        saves.append(time.perf_counter() - t)
        return out

    DatasetWriter.save_episode = timed
    with tempfile.TemporaryDirectory(prefix="robo-wbench-") as tmp:
        over = ["env=pick_place", f"paths.calibration={tmp}/cal", f"paths.raw_dataset={tmp}/raw",
                "tracking.enabled=false", f"record.episodes={episodes}", f"record.video_codec={codec}"]
        cfg = validate(compose(over, root=Path(__file__).resolve().parents[1]))
        for name in ("calibrate", "record"):
            stage = stages()[name]
            t0 = time.perf_counter()
            out = stage.fn(stage.view(cfg))
        wall = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in Path(tmp, "raw").rglob("*") if p.is_file())
        files = len(list(Path(tmp, "raw").glob("videos/*/*/*.mp4")))
        shutil.rmtree(Path(tmp, "raw"))
    first, last = statistics.median(saves[:50]) * 1e3, statistics.median(saves[-50:]) * 1e3
    print(f"record pick_place x{episodes}, 2 cameras 96x96, {codec}: {out['frames']} frames in {wall:.0f} s; "
          f"save_episode median first 50 {first:.1f} ms, last 50 {last:.1f} ms, ratio {last / first:.2f} "
          f"(flat: <= 1.5); max {max(saves) * 1e3:.0f} ms; dataset {size / 2**20:.1f} MiB in {files} video files")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--long", action="store_true", help="time every save of a long pick_place recording")
    ap.add_argument("--long-episodes", type=int, default=500)
    ap.add_argument("--long-codec", default="h264", help="--long: the codec (the record default, h264)")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--codec", default="libsvtav1")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if args.long:
        long_recording(args.long_episodes, args.long_codec)
        return
    res = []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="robo-wbench-") as tmp:
            res.append(run(Path(tmp) / "ds", args.episodes, args.frames, args.codec))
    med = {k: statistics.median(x[k] for x in res) for k in res[0]}
    runs = ", ".join(f"{x['fps']:,.0f}" for x in res)
    print(f"writer {args.codec}, 2 cameras 96x96, {args.episodes}x{args.frames} frames: median "
          f"{med['fps']:,.0f} frames/s (runs {runs}); add_frame p50 "
          f"{med['p50_us']:.0f} us p99 {med['p99_us']:.0f} us; save_episode {med['save_ms']:.0f} ms; "
          f"queue blocked {med['blocked_s']:.2f} s")


if __name__ == "__main__":
    main()
