"""pick_place eval episodes by how close the cube's yaw is to the expert's grasp-roll flip.

    .venv/bin/python benchmarks/grasp_flip.py runs/seeds/eval/act_s0/episodes.jsonl [more.jsonl ...]

The cube is symmetric every quarter turn, so the expert grasps with the smallest wrist roll: where
the cube's yaw relative to the arm's pan crosses +-45 degrees, the demonstrated roll jumps by 90.
Each episode's scene is rebuilt from its seed (the env's own randomisation), and the episodes are
binned by the distance of that relative yaw from the nearest flip. If few-step samplers blended
the two rolls there, success would dip in the first bins.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

BINS = [(0, 5), (5, 10), (10, 20), (20, 30), (30, 45.01)]


def flip_distance(cube_xy, cube_yaw: float) -> float:
    """Degrees between the cube's yaw relative to the arm's pan and the nearest roll flip."""
    relative = np.degrees(np.arctan2(cube_xy[1], cube_xy[0]) - cube_yaw)
    return float(45 - abs(relative - 90 * np.round(relative / 90)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("episodes", nargs="+", help="episodes.jsonl files of pick_place evals")
    args = ap.parse_args()
    import robo  # noqa: F401  (MUJOCO_GL before mujoco loads)
    from robo.config import preset
    from robo.env import make_env

    env = make_env(preset("env", "pick_place", cameras=[]))
    rows = []
    for path in args.episodes:
        for line in Path(path).read_text().splitlines():
            episode = json.loads(line)
            if episode.get("ablation"):
                continue
            _, info = env.reset(seed=int(episode["seed"]))
            meta = info["episode_metadata"]
            rows.append((flip_distance(meta["cube"], meta["cube_yaw"]), bool(episode["success"]),
                         episode.get("failure_mode")))
    print("| degrees from the flip | episodes | success | missed grasp |")
    print("|---|---:|---:|---:|")
    for lo, hi in BINS:
        mine = [r for r in rows if lo <= r[0] < hi]
        if mine:
            ok = sum(r[1] for r in mine) / len(mine)
            missed = sum(r[2] == "missed_grasp" for r in mine) / len(mine)
            print(f"| {lo}–{min(hi, 45):.0f} | {len(mine)} | {100 * ok:.0f}% | {100 * missed:.0f}% |")


if __name__ == "__main__":
    main()
