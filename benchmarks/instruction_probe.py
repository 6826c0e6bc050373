"""Does a policy's first motion depend on the instruction? On pick_place_multi, from the same reset,
the policy is told each cube in turn and runs `--steps` steps (the expert is beside the named cube
after 25); the table counts which cube the gripper is then nearest. A policy that reads the
instruction fills the diagonal; one that ignores it gives the same row whatever it is told.

    .venv/bin/python benchmarks/instruction_probe.py --params pipelines/language/params.yaml \
        --checkpoint runs/x/checkpoints/vla_s0 [--steps 45] [--seeds 8] [--expert]

`--dataset D --episodes A:B` asks the same without the simulator, at each demo's first frame: the
chunk's action `--at` steps ahead told each cube, under `--draws` noise draws each. If it moves
more between draws than between instructions, the noise, not the instruction, picks the cube.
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


def spread(predict, frames, objects: list[str], draws: int) -> dict[str, float]:
    """`frames`: (task, object, demo action) of first frames; `predict(i, task, draw)`: the action
    for frame i told `task` under noise draw `draw`. Returns the spread of the prediction across
    instructions (of the means over draws) and across draws (per instruction), and the share of
    frames where the own instruction's mean is the one nearest the demo."""
    across_told, across_draws, own = [], [], 0
    for i, (task, named, demo) in enumerate(frames):
        told = np.array([[predict(i, task.replace(named, colour), d) for d in range(draws)] for colour in objects])
        means = told.mean(1)
        across_told.append(means.std(0).mean())
        across_draws.append(told.std(1).mean())
        own += int(np.argmin(np.linalg.norm(means - demo, axis=1)) == objects.index(named))
    return {"across_instructions": float(np.mean(across_told)), "across_draws": float(np.mean(across_draws)),
            "own_nearest": own / len(frames)}


def dataset_spread(args) -> None:
    import json

    import torch

    from robo.train.checkpoint import load_policy
    from robo.train.data import read_meta, windowed_dataset

    torch.set_num_threads(2)
    policy = load_policy(args.checkpoint)
    fps, features, _ = read_meta(args.dataset)
    data = windowed_dataset(args.dataset, policy.config.delta_timestamps(fps, features),
                            image_size=policy.config.image_size())
    start, _, stop = (args.episodes or "0:").partition(":")
    frames, batches = [], []
    for ep in range(data.meta.total_episodes)[int(start or 0): int(stop) if stop else None]:
        episode = data.meta.episodes[ep]
        meta = episode["metadata"]
        meta = json.loads(meta) if isinstance(meta, str) else meta
        batch = data.batch_at(np.array([int(episode["dataset_from_index"])]))
        batches.append(batch)
        frames.append((batch["task"][0], meta["object"], batch["action"][0, args.at].numpy()))

    def predict(i: int, told: str, draw: int) -> np.ndarray:
        chunk = policy.predict_action_chunk({**batches[i], "task": [told]}, torch.Generator().manual_seed(draw))
        return chunk[0, args.at].numpy()

    objects = sorted({named for _, named, _ in frames})
    figures = spread(predict, frames, objects, args.draws)
    print(f"{args.checkpoint} on {args.dataset}, {len(frames)} first frames: the action {args.at} steps into the "
          f"chunk, told each of {', '.join(objects)}, {args.draws} noise draws each")
    print(f"  spread across instructions {figures['across_instructions']:.4f}, across noise draws "
          f"{figures['across_draws']:.4f}; the own instruction's nearest the demo: {figures['own_nearest']:.0%} "
          f"(chance {1 / len(objects):.0%})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, help="the simulated probe's parameter file")
    ap.add_argument("--checkpoint", type=Path)
    ap.add_argument("--expert", action="store_true", help="probe the scripted expert instead (the reference)")
    ap.add_argument("--steps", type=int, default=45)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--dataset", type=Path, help="offline: the first frames of this dataset's demos")
    ap.add_argument("--episodes", help="START:STOP of the dataset's episodes (default: all)")
    ap.add_argument("--draws", type=int, default=4)
    ap.add_argument("--at", type=int, default=24, help="the chunk step compared (the expert is beside the cube by 25)")
    args = ap.parse_args()
    if not args.expert and args.checkpoint is None:
        ap.error("give --checkpoint or --expert")
    if args.dataset is not None:
        return dataset_spread(args)

    if args.params is None:
        ap.error("give --params (or --dataset for the offline probe)")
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
