"""robo edit's speed against recording and copying: deleting 10% of the episodes of a pick_place
dataset (two cameras) as a share of the time `robo record` took to write it, and merging two such
datasets against `cp -r` of their folders. Medians of --repeats runs, measured in one process run.

    .venv/bin/python benchmarks/edit_speed.py [--episodes 500] [--repeats 5] [--out reports/edit/cpu.json]

Both datasets are recorded with `robo record` (scripted expert, 96x96 renders, the real writer) and
compacted by `robo stats` as the pipeline does (LeRobot's 100/200 MB files), so the delete cuts real
concatenated videos. The edits run through the library entry the stage calls (robo.edit.edit).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def robo(*args: str) -> float:
    """Run a robo stage through the CLI; its wall time."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "ROBO_PROJECT": str(ROOT)}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "robo", *args, "tracking.enabled=false"], check=True, env=env,
                   capture_output=True, cwd=ROOT)
    return time.perf_counter() - t0


def record(tmp: Path, name: str, episodes: int, seed: int) -> tuple[Path, float]:
    """A compacted dataset of `episodes` pick_place episodes; the wall time of its `robo record`."""
    common = ["env=pick_place", f"paths.root={tmp / name}"]
    robo("calibrate", *common)
    took = robo("record", *common, f"record.episodes={episodes}", f"record.seed={seed}")
    robo("stats", *common, f"paths.annotated_dataset={tmp / name / 'raw'}", "stats.image_samples_per_episode=2")
    return tmp / name / "dataset", took


def edit(inputs: list[Path], out: Path, **ops) -> float:
    import dataclasses

    from robo.config import preset
    from robo.edit import edit as run

    shutil.rmtree(out, ignore_errors=True)
    options = dataclasses.replace(preset("edit", inputs=[str(p) for p in inputs]), **ops)
    t0 = time.perf_counter()
    run(options, output=out)
    return time.perf_counter() - t0


def copy(inputs: list[Path], out: Path) -> float:
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir()
    t0 = time.perf_counter()
    for k, p in enumerate(inputs):
        subprocess.run(["cp", "-r", str(p), str(out / f"in{k}")], check=True)
    subprocess.run(["sync", "-f", str(out)], check=True)  # cp's bytes on disk, as edit's atomic writes are
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None, help="also write the figures to this JSON")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="robo-edit-bench-"))
    try:
        a, record_s = record(tmp, "a", args.episodes, 0)
        b, _ = record(tmp, "b", args.episodes, 10_000)
        tenth = list(range(0, args.episodes, 10))  # 10%, spread over every file
        delete = [edit([a], tmp / "deleted", delete={"episodes": tenth}) for _ in range(args.repeats)]
        merge = [edit([a, b], tmp / "merged") for _ in range(args.repeats)]
        cp = [copy([a, b], tmp / "copied") for _ in range(args.repeats)]
        size = sum(p.stat().st_size for p in a.rglob("*") if p.is_file()) / 2**20
        figures = {
            "episodes": args.episodes, "dataset_mb": round(size, 1), "record_s": round(record_s, 2),
            "delete_10pct_s": round(statistics.median(delete), 3),
            "delete_share_of_record": round(statistics.median(delete) / record_s, 4),
            "merge_two_s": round(statistics.median(merge), 3), "cp_r_two_s": round(statistics.median(cp), 3),
            "merge_over_cp": round(statistics.median(merge) / statistics.median(cp), 3),
            "repeats": args.repeats,
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(figures, indent=2))
    if args.out:
        from robo import atomic
        from robo.provenance import machine

        atomic.write_json(args.out, {**figures, "machine": machine(), "command": " ".join(sys.argv)})


if __name__ == "__main__":
    main()
