"""Recording throughput: `robo record env=pick_place` with both cameras at 96x96, encoding included.

    .venv/bin/python benchmarks/sim_record.py [--episodes 10] [--runs 3]
                                              [--codec h264 --codec libsvtav1] [--profile]

Prints frames/s of each run (frames recorded / wall time of the whole record() call: sim,
rendering, the expert, the servo bus, video encoding and the per-episode commits), the CPU
time per frame over all threads (independent of what else runs on the machine), and the
median per codec; runs of the codecs are interleaved. Target: >= 300 frames/s (10x real time).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import robo  # noqa: E402,F401  (sets MUJOCO_GL=egl before mujoco loads)


def one_run(episodes: int, codec: str, work: Path, profile: bool) -> tuple[float, dict]:
    from robo.config import compose, validate
    from stages import stages

    def stage(name, cfg):  # the stage's own run(), what `robo record` executes
        return stages()[name].fn(stages()[name].view(cfg))

    cal, raw = work / "cal", work / "raw"
    over = ["env=pick_place", f"paths.calibration={cal}", f"paths.raw_dataset={raw}",
            "tracking.enabled=false", f"record.episodes={episodes}", f"record.video_codec={codec}",
            "env.image_size=96"]
    cfg = validate(compose(over, root=ROOT))
    stage("calibrate", cfg)
    t0, c0 = time.perf_counter(), time.process_time()
    if profile:
        import cProfile
        import pstats
        prof = cProfile.Profile()
        out = prof.runcall(stage, "record", cfg)
        pstats.Stats(prof).sort_stats("tottime").print_stats(15)
    else:
        out = stage("record", cfg)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    out["cpu_ms_per_frame"] = 1e3 * cpu / out["frames"]  # all threads: sim, render, encoding
    return out["frames"] / wall, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--codec", action="append", help="h264 and/or libsvtav1 (default: both)")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--switch-interval", type=float, default=None,
                    help="sys.setswitchinterval for the run (GIL hand-over experiments)")
    args = ap.parse_args()
    if args.switch_interval is not None:
        sys.setswitchinterval(args.switch_interval)
    from robo.console import set_quiet

    set_quiet(True)
    codecs = args.codec or ["h264", "libsvtav1"]
    rates: dict[str, list[float]] = {c: [] for c in codecs}
    cpus: dict[str, list[float]] = {c: [] for c in codecs}
    with tempfile.TemporaryDirectory() as tmp:  # warm-up: imports, first GL context
        one_run(1, codecs[0], Path(tmp), False)
    for i in range(args.runs):
        for codec in codecs:
            with tempfile.TemporaryDirectory() as tmp:
                fps, out = one_run(args.episodes, codec, Path(tmp), args.profile)
            rates[codec].append(fps)
            cpus[codec].append(out["cpu_ms_per_frame"])
            print(f"run {i} {codec}: {out['frames']} frames in {out['episodes']} episodes, "
                  f"{fps:.0f} frames/s, CPU {out['cpu_ms_per_frame']:.2f} ms/frame over all threads "
                  f"(discarded takes {out['discarded_takes']})")
    for codec in codecs:
        med = statistics.median(rates[codec])
        print(f"pick_place record, 2 cameras 96x96, {codec}: median {med:.0f} frames/s, "
              f"CPU {statistics.median(cpus[codec]):.2f} ms/frame, over {args.runs} runs "
              f"(target >= 300) -> {'PASS' if med >= 300 else 'BELOW TARGET'}")

if __name__ == "__main__":
    main()
