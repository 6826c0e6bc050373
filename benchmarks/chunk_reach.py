"""How far from the demonstration's does a chunk put the gripper? On an arm task's dataset, from
frame `--start` of each demo, the chunk's action `--ahead` steps on is run through the arm's
forward kinematics and compared (x, y, in cm) with the demo's own action there.

    .venv/bin/python benchmarks/chunk_reach.py --params pipelines/lesp/params.yaml \
        --checkpoint runs/x/checkpoints/vla_s0 --dataset pipelines/lesp/data/dataset \
        --episodes 10,30,50 [--start 0 --ahead 29] [--start 31 --ahead 20] [--draws 3]

From frame 0 with `--ahead 29` this is where the first chunk ends over the cube: the one place
where the policy must find the named cube from the start pose; from frame 31 (already over it)
the descent. Each start prints the median error of single draws and of the draws' mean (a bias
that every draw shares, not noise). `--episodes` takes A:B or a comma list (e.g. the held-out ones).
`--objects red green blue` (a dataset with observation.environment_state named red.x, red.y, ...)
also splits the draws' mean error into its part towards the centroid of the objects the task does
not name and the part across it: a policy that blends the objects' positions errs towards them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np


def episodes(spec: str, total: int) -> list[int]:
    if "," in spec or spec.isdigit():
        return [int(e) for e in spec.split(",")]
    start, _, stop = spec.partition(":")
    return list(range(total))[int(start or 0): int(stop) if stop else None]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, required=True, help="parameter file whose env gives the kinematics")
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--dataset", type=Path, required=True)
    ap.add_argument("--episodes", default="0:10")
    ap.add_argument("--start", type=int, action="append", help="frame of each demo the chunk starts at")
    ap.add_argument("--ahead", type=int, action="append", help="the chunk step compared, one per --start")
    ap.add_argument("--draws", type=int, default=3)
    ap.add_argument("--objects", nargs="*", default=[], help="object names in the environment state; the task "
                    "names one")
    args = ap.parse_args()
    starts, aheads = args.start or [0, 31], args.ahead or [29, 20]
    if len(starts) != len(aheads):
        ap.error("give one --ahead per --start")

    import torch

    from robo.config import validate
    from robo.config.compose import load_params
    from robo.env import make_env
    from robo.env.ik import SiteIK
    from robo.env.pick_place.task import ARM
    from robo.train.checkpoint import load_policy
    from robo.train.data import read_meta, windowed_dataset

    torch.set_num_threads(2)
    env = make_env(validate(load_params(args.params)).env)
    ik = SiteIK(env.model, "grip", list(ARM))
    policy = load_policy(args.checkpoint)
    fps, features, _ = read_meta(args.dataset)
    data = windowed_dataset(args.dataset, policy.config.delta_timestamps(fps, features),
                            image_size=policy.config.image_size())
    chosen = episodes(args.episodes, data.meta.total_episodes)

    def xy(q: np.ndarray) -> np.ndarray:
        return ik.forward(q[: len(ARM)].astype(np.float64))[0][:2]

    names = features.get("observation.environment_state", {}).get("names") or []

    def towards_others(batch, error: np.ndarray) -> tuple[float, float]:
        """(along, across) cm of `error` against the direction from the named object to the others' centroid."""
        state = batch["observation.environment_state"][0, -1].numpy()
        where = {o: state[[names.index(f"{o}.x"), names.index(f"{o}.y")]] for o in args.objects}
        named = [o for o in args.objects if o in str(batch["task"][0]).split()]
        if len(named) != 1:
            raise SystemExit(f"task {batch['task'][0]!r} names {named}, not one of {args.objects}")
        u = np.mean([p for o, p in where.items() if o != named[0]], 0) - where[named[0]]
        u /= np.linalg.norm(u)
        return float(error @ u) * 100, abs(float(error @ np.array([-u[1], u[0]]))) * 100

    print(f"{args.checkpoint} on {args.dataset}, {len(chosen)} demos, {args.draws} draws each")
    for start, ahead in zip(starts, aheads, strict=True):
        single, mean, along, across = [], [], [], []
        for ep in chosen:
            batch = data.batch_at(np.array([int(data.meta.episodes[ep]["dataset_from_index"]) + start]))
            demo = xy(batch["action"][0, ahead].numpy())
            got = np.array([xy(policy.predict_action_chunk(batch, torch.Generator().manual_seed(d))[0, ahead].numpy())
                            for d in range(args.draws)])
            single.extend(np.linalg.norm(got - demo, axis=1) * 100)
            mean.append(np.linalg.norm(got.mean(0) - demo) * 100)
            if args.objects:
                a, c = towards_others(batch, got.mean(0) - demo)
                along.append(a)
                across.append(c)
        print(f"  from frame {start}, {ahead} steps on: {np.median(single):.2f} cm (single draws, median), "
              f"{np.median(mean):.2f} cm (the draws' mean)")
        if args.objects:
            print(f"    the draws' mean error towards the other objects: {np.median(along):+.2f} cm (median), "
                  f"across: {np.median(across):.2f} cm")


if __name__ == "__main__":
    main()
