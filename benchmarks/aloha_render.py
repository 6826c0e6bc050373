"""ALOHA transfer-cube control steps/s (physics + camera renders), gym-aloha's env against robo's.

    MUJOCO_GL=egl .venv-aloha/bin/python benchmarks/aloha_render.py [--steps 40] [--runs 3]

Rows, each the median of --runs runs of --steps steps from a reset (the arms holding still), each
in its own process (GL contexts of one row do not touch the next):
- `gym-aloha AlohaEnv`: the package's own env; its task renders top, angle and front_close at
  480 x 640 with the scene's 4096 shadow map and 4x multisampling every step;
- robo's `env=aloha_transfer_cube` with the top camera at 480 x 640, package visual settings;
- the same with robo's cheap settings (no shadows, no multisampling, coarse tessellation);
- the same at the CPU preset's 96 x 128;
- physics only (no camera).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import robo  # noqa: F401  (sets MUJOCO_GL=egl before mujoco loads)


def robo_env(size: tuple[int, int] | None, fast: bool):
    from omegaconf import OmegaConf

    from robo.env.aloha_transfer_cube.task import AlohaTransferCubeEnv

    cfg = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf/env/aloha_transfer_cube.yaml")
    cfg.cameras = ["top"] if size else []
    if size:
        cfg.image_size, cfg.image_width = size
    return AlohaTransferCubeEnv(cfg, fast_visual=fast)


def gym_aloha_env():
    from gym_aloha.env import AlohaEnv

    return AlohaEnv("transfer_cube", obs_type="pixels_agent_pos")


def steps_per_s(env, steps: int, hold) -> float:
    env.reset(seed=0)
    action = hold(env)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--row", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    from gym_aloha.constants import START_ARM_POSE

    start = np.array([*START_ARM_POSE[:6], 0.1, *START_ARM_POSE[8:14], 0.1], dtype=np.float32)
    rows = [
        ("gym-aloha AlohaEnv (3 cameras, 480x640, package visuals)", gym_aloha_env, lambda e: start),
        ("robo, top 480x640, package visuals", lambda: robo_env((480, 640), False), lambda e: e.hold_action()),
        ("robo, top 480x640, cheap visuals", lambda: robo_env((480, 640), True), lambda e: e.hold_action()),
        ("robo, top 96x128, cheap visuals (CPU preset)", lambda: robo_env((96, 128), True), lambda e: e.hold_action()),
        ("robo, physics only", lambda: robo_env(None, True), lambda e: e.hold_action()),
    ]
    if args.row is not None:
        _, build, hold = rows[args.row]
        env = build()
        try:
            print(statistics.median(steps_per_s(env, args.steps, hold) for _ in range(args.runs)))
        finally:
            env.close()
        return
    print(f"{'setting':<58} {'steps/s':>9}  (median of {args.runs} x {args.steps} steps)")
    base = None
    for i, (name, _, _) in enumerate(rows):
        out = subprocess.run([sys.executable, __file__, "--row", str(i), "--steps", str(args.steps),
                              "--runs", str(args.runs)], capture_output=True, text=True, check=True)
        rate = float(out.stdout.split()[-1])
        base = base or rate
        print(f"{name:<58} {rate:>9.1f}  ({rate / base:.1f}x)")


if __name__ == "__main__":
    main()
