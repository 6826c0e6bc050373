"""Does a policy's first motion depend on the instruction? On pick_place_multi, from the same reset,
the policy is told each cube in turn and runs `--steps` steps (the expert is beside the named cube
after 25); the table counts which cube the gripper is then nearest. A policy that reads the
instruction fills the diagonal; one that ignores it gives the same row whatever it is told.

    .venv/bin/python benchmarks/instruction_probe.py --params pipelines/language/params.yaml \
        --checkpoint runs/x/checkpoints/vla_s0 [--steps 45] [--seeds 8] [--expert]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def probe(env, robot, act, reset, steps: int, seeds: int) -> np.ndarray:
    """(cubes, cubes) counts: row = the cube named, column = the cube nearest the grip site."""
    hits = np.zeros((len(env.objects), len(env.objects)), int)
    for seed in range(seeds):
        for i, colour in enumerate(env.objects):
            info = robot.reset(seed=10_000 + seed)
            obs = robot.get_observation()
            reset(obs, info, colour, seed)
            for _ in range(steps):
                robot.send_action(act(obs))
                obs = robot.get_observation()
            grip = env.data.site_xpos[env._grip][:2]
            hits[i, int(np.argmin(np.linalg.norm(env.cube_positions()[:, :2] - grip, axis=1)))] += 1
    return hits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, required=True)
    ap.add_argument("--checkpoint", type=Path)
    ap.add_argument("--expert", action="store_true", help="probe the scripted expert instead (the reference)")
    ap.add_argument("--steps", type=int, default=45)
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args()
    if not args.expert and args.checkpoint is None:
        ap.error("give --checkpoint or --expert")

    import torch

    from robo.config import validate
    from robo.config.compose import load_params
    from robo.env import make_env
    from robo.policy.base import observation_to_batch
    from robo.robot import make_robot

    torch.set_num_threads(1)
    cfg = validate(load_params(args.params))
    env = make_env(cfg.env)
    if not hasattr(env, "objects"):
        raise SystemExit(f"{args.params}: env {cfg.env.name} names no objects (use pick_place_multi)")
    robot = make_robot(cfg.robot, env, Path(cfg.paths.calibration))
    robot.connect()
    target = env.targets[0]
    phrasing = str(cfg.env.instructions[0])
    state: dict = {}

    if args.expert:
        def reset(obs, info, colour, seed):
            told = {**info, "episode_metadata": {**info["episode_metadata"], "object": colour, "target": target}}
            state["expert"] = env.expert()
            state["expert"].reset(obs, told, np.random.default_rng(seed))

        def act(obs):
            return state["expert"].act(obs)
    else:
        from robo.train.checkpoint import load_policy

        policy = load_policy(args.checkpoint)

        def reset(obs, info, colour, seed):
            policy.reset()
            state["task"] = phrasing.format(object=colour, target=target)
            state["generator"] = torch.Generator().manual_seed(seed)

        def act(obs):
            batch = observation_to_batch(obs, task=state["task"])
            return policy.select_action(batch, state["generator"])[0].cpu().numpy()

    hits = probe(env, robot, act, reset, args.steps, args.seeds)
    who = "expert" if args.expert else str(args.checkpoint)
    print(f"{who}: told each cube ({phrasing!r}), the cube nearest the gripper after {args.steps} steps "
          f"({args.seeds} resets)")
    print("told \\ nearest  " + "  ".join(f"{c:>6}" for c in env.objects))
    for colour, row in zip(env.objects, hits, strict=True):
        print(f"{colour:>14}  " + "  ".join(f"{v:>6}" for v in row))
    print(f"nearest the named cube: {np.trace(hits)}/{hits.sum()} = {np.trace(hits) / hits.sum():.0%} "
          f"(chance {1 / len(env.objects):.0%})")


if __name__ == "__main__":
    main()
