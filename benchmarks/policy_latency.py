"""Inference latency per action chunk at batch 1, state input (the obstacle task's sizes).

    .venv/bin/python benchmarks/policy_latency.py [--threads 2] [--repeats 50] [--policies diffusion flow act bc]
    .venv/bin/python benchmarks/policy_latency.py --threads 2 --policies \
        --checkpoint pipelines/language/data/checkpoints/vla --task "put the red cube on the left pad"

Prints the median and the 10th/90th percentiles in ms per `predict_action_chunk` call (for
diffusion/flow: the FastUNet sampler, built by the first call). Configs: conf/policy/<name>.yaml,
except that diffusion/flow use the U-Net widths of --down-dims (default [64, 128, 256]: about
4.5 M parameters, the size the goals are set for; 10 DDIM / Euler steps).
vla: conf/policy/vla.yaml, the instruction encoded once and cached (as serving does); its
parameters are counted as trainable and frozen (the MiniLM encoder).
--checkpoint times trained checkpoints instead (state-only ones: its state features at zero, told
--task), named ckpt:<folder>.
Goals: diffusion and flow <= 30 ms, act <= 10 ms, vla <= 40 ms (run with --threads 2). The
machine is shared: compare medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from robo.config import preset

GOALS_MS = {"diffusion": 30.0, "flow": 30.0, "act": 10.0, "vla": 40.0}


def features(state_dim: int, action_dim: int) -> dict:
    return {"observation.state": {"dtype": "float32", "shape": [state_dim]},
            "action": {"dtype": "float32", "shape": [action_dim]}}


def stats_for(feats: dict) -> dict:
    return {k: {"mean": np.zeros(v["shape"]), "std": np.ones(v["shape"]), "min": -np.ones(v["shape"]),
                "max": np.ones(v["shape"])} for k, v in feats.items()}


def build(name: str, state_dim: int, action_dim: int, down_dims: list[int]):
    feats = features(state_dim, action_dim)
    cfg = preset("policy", name, **({"down_dims": down_dims} if name in ("diffusion", "flow") else {}))
    return cfg.build(feats, stats_for(feats)).eval()


def checkpoint_obs(policy, directory: str, task: str) -> dict:
    if policy.image_keys:
        raise SystemExit(f"{directory}: the policy reads cameras {policy.image_keys}; --checkpoint times "
                         "state-only checkpoints")
    obs = {k: torch.zeros(1, *policy.features[k]["shape"]) for k in policy.state_keys}
    return {**obs, "task": [task]}


def time_chunks(policy, repeats: int, obs: dict) -> list[float]:
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):  # warm-up: allocator, the sampler's weight layouts and buffers
        policy.predict_action_chunk(obs, gen)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        policy.predict_action_chunk(obs, gen)
        times.append((time.perf_counter() - start) * 1000)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--down-dims", type=int, nargs="+", default=[64, 128, 256])
    ap.add_argument("--repeats", type=int, default=30, help="chunks per policy per round")
    ap.add_argument("--rounds", type=int, default=3, help="rounds, policies interleaved (load drifts)")
    ap.add_argument("--state-dim", type=int, default=10)
    ap.add_argument("--action-dim", type=int, default=7)
    ap.add_argument("--policies", nargs="*", default=["diffusion", "flow", "act", "bc", "vla"])
    ap.add_argument("--checkpoint", nargs="*", default=[], help="trained checkpoint folders to time as well")
    ap.add_argument("--task", default="pass the post on the left", help="the instruction given")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"threads={args.threads} rounds={args.rounds} x repeats={args.repeats} state={args.state_dim} "
          f"action={args.action_dim} load average={os.getloadavg()[0]:.2f}")
    policies = {n: build(n, args.state_dim, args.action_dim, args.down_dims) for n in args.policies}
    plain = {"observation.state": torch.randn(1, args.state_dim), "task": [args.task]}
    inputs = {n: plain for n in policies}
    for directory in args.checkpoint:
        from robo.train.checkpoint import load_policy

        name = f"ckpt:{Path(directory).name}"  # apart from the conf/policy one of the same name
        policies[name] = load_policy(directory).eval()
        inputs[name] = checkpoint_obs(policies[name], directory, args.task)
    samples: dict[str, list[list[float]]] = {n: [] for n in policies}
    for _ in range(args.rounds):
        for name, policy in policies.items():
            samples[name].append(time_chunks(policy, args.repeats, inputs[name]))
    width = max([10, *(len(n) for n in policies)])
    print(f"{'policy':<{width}} {'params':>8} {'median':>9} {'best round':>11} {'p10':>8} {'p90':>8}  goal")
    for name, rounds in samples.items():
        times = [t for r in rounds for t in r]
        median = statistics.median(times)
        best = min(statistics.median(r) for r in rounds)
        q = np.percentile(times, [10, 90])
        params = sum(p.numel() for p in policies[name].parameters()) / 1e6
        language = getattr(policies[name], "language", None)
        if language is not None:
            frozen = sum(p.numel() for p in language.model.parameters()) / 1e6
            print(f"{name}: {params:.2f}M trainable, {frozen:.2f}M frozen ({language.identity['encoder']})")
        goal = GOALS_MS.get(name if name in args.policies else getattr(policies[name].config, "name", name))
        verdict = "" if goal is None else f"<= {goal:.0f} ms {'ok' if median <= goal else 'MISSED'}"
        print(f"{name:<{width}} {params:>7.2f}M {median:>7.2f}ms {best:>9.2f}ms {q[0]:>6.2f}ms {q[1]:>6.2f}ms  "
              f"{verdict}")


if __name__ == "__main__":
    main()
