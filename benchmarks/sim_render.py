"""Offscreen rendering speed per 96x96 camera: MuJoCo's default visual settings vs the tuned ones.

    .venv/bin/python benchmarks/sim_render.py [--frames 300] [--runs 5] [--ablate]

For each task and camera: frames/s of `CameraRenderer` (update_scene + render + readback) on a
state of a scripted episode, median of --runs runs. `default` is the task model with MuJoCo's
default <visual> quality (4096 shadow map, 4x multisampling, 28x16 tessellation, 640x480
offscreen buffer); `tuned` is what the tasks use. --ablate also puts back one default setting at
a time to show what each costs. Target: >= 500 frames/s per camera (software GL, MUJOCO_GL=egl).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import robo  # noqa: F401  (sets MUJOCO_GL=egl before mujoco loads)
from robo.env import render as rd


def ablations() -> dict[str, str]:
    """Tuned <visual> with one default setting put back."""
    tuned = rd.FAST_VISUAL
    q = 'shadowsize="0" offsamples="0" numslices="8" numstacks="2" numquads="1"'
    return {
        "+shadows": tuned.replace(q, q.replace('shadowsize="0"', 'shadowsize="4096"')),
        "+4x MSAA": tuned.replace(q, q.replace('offsamples="0"', 'offsamples="4"')),
        "+28x16 tessellation": tuned.replace(q, q.replace('numslices="8" numstacks="2"',
                                                          'numslices="28" numstacks="16"')),
        "+640x480 buffer": tuned.replace('offwidth="{size}" offheight="{size}"',
                                         'offwidth="640" offheight="480"'),
    }


def make(task: str, variant: str, visual: str | None):
    """The task env with cameras: `default` is MuJoCo's defaults (and shadow-casting lights);
    otherwise `visual` replaces the tuned <visual> block (None: tuned as is)."""
    from robo.config import preset
    from robo.env.obstacle.task import ObstacleEnv
    from robo.env.pick_place.task import PickPlaceEnv
    from robo.env.pick_place_multi.task import PickPlaceMultiEnv

    cls = {"obstacle": ObstacleEnv, "pick_place": PickPlaceEnv, "pick_place_multi": PickPlaceMultiEnv}[task]
    cfg = preset("env", task, image_size=96, **({"cameras": ["top"]} if task == "obstacle" else {}))
    if variant == "default":
        return cls(cfg, fast_visual=False)
    saved, build = rd.FAST_VISUAL, cls.build_xml
    if visual is not None:
        rd.FAST_VISUAL = visual
    if variant == "+shadows":  # shadow maps exist only for lights that cast shadows
        cls.build_xml = lambda self, fast_visual=True: build(self, fast_visual).replace(
            ' castshadow="false"', "")
    try:
        return cls(cfg, fast_visual=True)
    finally:
        rd.FAST_VISUAL, cls.build_xml = saved, build


def settle(env, steps: int = 40) -> None:
    """Put the scene in a typical mid-episode state (the arm over the table)."""
    import numpy as np

    obs, info = env.reset(seed=0)
    ex = env.expert()
    ex.reset(obs, info, np.random.default_rng(0))
    for _ in range(steps):
        obs, *_ = env.step(ex.act(obs))


def fps(env, cam: str, frames: int) -> float:
    """Frames/s over `frames` renders, fewer for slow variants (each timing lasts ~<= 0.5 s)."""
    r = env._renderer._renderers[cam]
    cid = env._renderer._ids[cam]
    t0 = time.perf_counter()
    for _ in range(3):
        r.update_scene(env.data, camera=cid)
        r.render()
    frames = int(min(frames, max(5, 0.5 * 3 / (time.perf_counter() - t0))))
    t0 = time.perf_counter()
    for _ in range(frames):
        r.update_scene(env.data, camera=cid)
        r.render()
    return frames / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--ablate", action="store_true")
    args = ap.parse_args()
    variants = {"default": rd.DEFAULT_VISUAL, "tuned": None}
    if args.ablate:
        variants.update(ablations())
    results: dict[tuple[str, str], dict[str, float]] = {}
    for task, cams in (("obstacle", ["top"]), ("pick_place", ["top", "wrist"]),
                       ("pick_place_multi", ["top", "wrist"])):
        envs = {name: make(task, name, vis) for name, vis in variants.items()}
        for env in envs.values():
            settle(env)
        for cam in cams:
            runs: dict[str, list[float]] = {name: [] for name in envs}
            for _ in range(args.runs):  # interleaved, so load changes hit every variant alike
                for name, env in envs.items():
                    runs[name].append(fps(env, cam, args.frames))
            results[(task, cam)] = {k: statistics.median(v) for k, v in runs.items()}
        for env in envs.values():
            env.close()
    names = list(variants)
    print(f"{'task/camera':<24}" + "".join(f"{n:>22}" for n in names) + f"{'tuned/default':>15}")
    for (task, cam), res in results.items():
        row = "".join(f"{res[n]:>18.0f} f/s" for n in names)
        print(f"{task + '/' + cam:<24}{row}{res['tuned'] / res['default']:>14.1f}x")
    worst = min(res["tuned"] for res in results.values())
    print(f"slowest tuned camera: {worst:.0f} frames/s per 96x96 camera (target >= 500) -> "
          f"{'PASS' if worst >= 500 else 'BELOW TARGET'}")


if __name__ == "__main__":
    main()
