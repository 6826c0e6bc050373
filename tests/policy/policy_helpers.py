"""Feature/stat tables shared by the policy tests."""

from __future__ import annotations

import numpy as np
import torch

from robo.dataset.features import is_image

NAMES = ["act", "bc", "diffusion", "flow", "vla"]


def table_stats(features: dict) -> dict:
    out = {}
    for key, ft in features.items():
        shape = (3, 1, 1) if is_image(key) else tuple(ft["shape"])
        out[key] = {"mean": np.zeros(shape), "std": np.ones(shape), "min": -np.ones(shape), "max": np.ones(shape)}
    return out


# one 32 x 32 camera and a 2-d state: the camera-reading tests (test_vision, test_film)
SIZE = 32
CAMERA_FEATS = {"observation.state": {"dtype": "float32", "shape": [2]}, "action": {"dtype": "float32", "shape": [1]},
                "observation.images.top": {"dtype": "video", "shape": [SIZE, SIZE, 3]}}
CAMERA_STATS = {"observation.state": {"mean": [0.0, 0.0], "std": [1.0, 1.0], "min": [-1.0, -1.0], "max": [1.0, 1.0]},
                "action": {"mean": [0.0], "std": [0.5], "min": [-1.0], "max": [1.0]},
                "observation.images.top": {k: torch.full((3, 1, 1), v).numpy() for k, v in
                                           (("mean", 0.1), ("std", 0.3), ("min", 0.0), ("max", 1.0))}}


# a one-number state that is always 0 and a chunk that is all -1 for "go left", all +1 for "go right":
# only the instruction says which
LEFT_RIGHT = {"go left": -1.0, "go right": 1.0}
STATE_1D = {"observation.state": {"dtype": "float32", "shape": [1]}, "action": {"dtype": "float32", "shape": [1]}}
STATS_1D = {k: {"mean": [0.0], "std": [1.0], "min": [-1.0], "max": [1.0]} for k in STATE_1D}


def mean_over(figure, seeds) -> dict[str, float]:
    """Each quantity of `figure(seed)` (a dict of floats) averaged over the training seeds. Float results
    differ between CPUs (ISA, reduction order): a test whose one-seed figure spreads near its bound
    asserts on the mean (benchmarks/learning_spread.py prints the spreads)."""
    runs = [figure(seed) for seed in seeds]
    return {k: sum(r[k] for r in runs) / len(runs) for k in runs[0]}


def fit(policy, make_batch, steps: int, lr: float = 2e-3):
    """`steps` AdamW steps of `policy` on the batches `make_batch()` draws; returns the policy."""
    opt = torch.optim.AdamW(policy.parameters(), lr=lr)
    for _ in range(steps):
        loss, _ = policy(make_batch())
        opt.zero_grad()
        loss.backward()
        opt.step()
    return policy


def train_left_right(name: str, steps: int, seed: int = 0, **values):
    """Policy `name` (tiny, no cameras) trained `steps` steps of 64 on the go left / go right task."""
    from robo_testing import tiny_policy

    from robo.policy import make_policy

    torch.manual_seed(seed)
    cfg = tiny_policy(name, cameras=[], **values)
    policy = make_policy(cfg, STATE_1D, STATS_1D)
    opt = torch.optim.AdamW(policy.parameters(), lr=2e-3)
    b = 64
    for _ in range(steps):
        tasks = [list(LEFT_RIGHT)[i] for i in torch.randint(0, 2, (b,))]
        sign = torch.tensor([LEFT_RIGHT[t] for t in tasks]).view(b, 1, 1)
        batch = {"observation.state": torch.zeros(b, cfg.n_obs_steps, 1), "action": sign.expand(b, cfg.horizon, 1),
                 "task": tasks}
        loss, _ = policy.compute_loss(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return policy


def follows_left_right(policy) -> float:
    """The share of 200 chunks (100 per instruction) that go the way they are told."""
    right = 0
    for task, sign in LEFT_RIGHT.items():
        obs = {"observation.state": torch.zeros(100, 1), "task": [task] * 100}
        chunks = policy.predict_action_chunk(obs, torch.Generator().manual_seed(1))
        right += int((torch.sign(chunks[:, :, 0].mean(1)) == sign).sum())
    return right / 200
