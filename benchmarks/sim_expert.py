"""Scripted experts: success rate over seeded episodes (no cameras), obstacle's left/right split,
pick_place_multi's episodes that moved the named cube to the named pad (`realised`).

    .venv/bin/python benchmarks/sim_expert.py [--episodes 100] [--env obstacle pick_place ...] \
        [--roll-noise 0.5] [--approach-noise 0.03]
    .venv-aloha/bin/python benchmarks/sim_expert.py --env aloha_transfer_cube   # outside tasks: their venv

Seeds are the ones `robo record` uses with record.seed=0 (episode k, first take); the sides are
the recorder's balanced assignment. Acceptance: >= 95% success for each task, split 40-60%.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import robo  # noqa: F401  (sets MUJOCO_GL=egl before mujoco loads)


def main() -> None:
    from robo.config import preset
    from robo.dataset.record import episode_seed
    from robo.env import make_env
    from robo.teleop.scripted import ScriptedTeleop

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--env", nargs="+", default=["obstacle", "pick_place", "pick_place_multi"])
    ap.add_argument("--roll-noise", type=float, default=None,
                    help="env.expert_roll_noise for pick_place and pick_place_multi (default: their config's)")
    ap.add_argument("--approach-noise", type=float, default=None,
                    help="env.expert_approach_noise (m) for pick_place and pick_place_multi (default: their config's)")
    args = ap.parse_args()
    for name in args.env:
        extra = {}
        if name.startswith("pick_place"):
            for key, value in (("expert_roll_noise", args.roll_noise), ("expert_approach_noise", args.approach_noise)):
                if value is not None:
                    extra[key] = value
        cfg = preset("env", name, cameras=[], **extra)
        env = make_env(cfg)
        teleop = ScriptedTeleop(None, env, seed=0)
        ok, sides, frames, collisions, followed = 0, [], 0, 0, 0
        t0 = time.perf_counter()
        for ep in range(args.episodes):
            seed = episode_seed(0, ep, 0)
            obs, info = env.reset(seed=seed)
            teleop.reset(obs, info, np.random.default_rng([seed, 1]), ep, ep)
            while True:
                obs, _, terminated, truncated, info = env.step(teleop.act(obs))
                frames += 1
                if terminated or truncated:
                    break
            ok += bool(info["is_success"])
            collisions += bool(info.get("collision", False))
            sides.append(teleop.metadata.get("expert_side"))
            goal = {k: info["episode_metadata"].get(k) for k in env.instruction_choices()}
            followed += bool(goal) and env.realised([]) == goal
        wall = time.perf_counter() - t0
        line = (f"{cfg.name}: expert success {ok}/{args.episodes} = {100 * ok / args.episodes:.0f}% "
                f"(target >= 95%), mean {frames / args.episodes:.0f} frames/episode, "
                f"{frames / wall:.0f} sim frames/s without cameras")
        if cfg.name == "obstacle":
            left = sides.count("left")
            line += (f"; left/right {left}/{args.episodes - left} "
                     f"({100 * left / args.episodes:.0f}% left, target 40-60%); collisions {collisions}")
        if cfg.name == "pick_place_multi":
            line += f"; named cube on the named pad {followed}/{args.episodes}"
        print(line)


if __name__ == "__main__":
    main()
