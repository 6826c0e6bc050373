"""Closed-loop rollouts of a policy in a simulated task, run inside one worker process."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np


def _hand_xy(env: Any, state: np.ndarray) -> list[float] | None:
    names = env.state_names()
    if "hand_x" in names and "hand_y" in names:
        return [float(state[names.index("hand_x")]), float(state[names.index("hand_y")])]
    return None


def run_episode(env: Any, policy: Any, seed: int, task: str, *, video: Path | None = None,
                ensemble: Any = None) -> dict[str, Any]:
    """One episode: receding-horizon chunks (or temporal ensembling), figures and the hand path."""
    import torch

    from robo.policies.base import observation_to_batch

    obs, info = env.reset(seed=seed)
    policy.reset()
    if ensemble is not None:
        ensemble.reset()
    generator = torch.Generator().manual_seed(seed)
    latencies: list[float] = []
    path = []
    total = 0.0
    frames = []
    done = False
    steps = 0
    while not done:
        xy = _hand_xy(env, obs["observation.state"])
        if xy is not None:
            path.append(xy)
        if video is not None:
            frames.append(env.render())
        batch = observation_to_batch(obs, task=task)
        t0 = time.perf_counter()
        if ensemble is not None:
            action, predicted = ensemble.step(policy, batch, generator)
        else:
            queued = len(policy._action_queue)
            action = policy.select_action(batch, generator)
            predicted = queued == 0
        if predicted:  # a new chunk was computed at this step
            latencies.append((time.perf_counter() - t0) * 1000.0)
        obs, reward, terminated, truncated, info = env.step(action[0].cpu().numpy())
        total += reward
        steps += 1
        done = terminated or truncated
    xy = _hand_xy(env, obs["observation.state"])
    if xy is not None:
        path.append(xy)
    if video is not None and frames:
        from robo.dataset.video import EpisodeEncoder

        frames.append(env.render())
        h, w = frames[0].shape[:2]
        enc = EpisodeEncoder(video, w, h, env.fps, codec="h264", crf=23, gop=30)
        for frame in frames:
            enc.encode(frame)
        enc.close()
    return {
        "seed": seed,
        "success": bool(info.get("is_success")),
        "collision": info.get("collision"),
        "return": total,
        "length": steps,
        "chunk_latency_ms": latencies,
        "hand_path": path,
    }


class TemporalEnsemble:
    """ACT's temporal ensembling: a chunk every step, overlapping predictions averaged with
    weights exp(-k*i), the oldest prediction weighted most (as in the ACT paper)."""

    def __init__(self, k: float):
        self.k = float(k)
        self.reset()

    def reset(self) -> None:
        self._chunks: list[tuple[int, Any]] = []
        self._t = 0

    def step(self, policy: Any, batch: dict, generator: Any) -> tuple[Any, bool]:
        import torch

        window = policy._push_obs(batch)
        chunk = policy.predict_action_chunk(window, generator)[0]  # (H, A)
        self._chunks.append((self._t, chunk))
        self._chunks = [(t0, c) for t0, c in self._chunks if self._t - t0 < c.shape[0]]
        preds = torch.stack([c[self._t - t0] for t0, c in self._chunks])  # oldest first
        weights = torch.exp(-self.k * torch.arange(len(preds), dtype=preds.dtype))
        action = (preds * weights[:, None]).sum(0) / weights.sum()
        self._t += 1
        return action[None], True


def worker(args: dict[str, Any]) -> list[dict[str, Any]]:
    """Entry point of a worker process: load the checkpoint, build the env, run its seeds."""
    import torch
    from omegaconf import OmegaConf

    from robo.evaluation.checks import load_checked
    from robo.sim import make_env

    torch.set_num_threads(1)
    env_cfg = OmegaConf.create(args["env"])
    env = make_env(env_cfg)
    policy = load_checked(Path(args["checkpoint"]), env, args["device"])
    if args.get("n_action_steps"):
        policy.config.n_action_steps = int(args["n_action_steps"])
    ensemble = TemporalEnsemble(args["temporal_ensemble"]) if args.get("temporal_ensemble") is not None else None
    out = []
    for seed, video in args["jobs"]:
        out.append(run_episode(env, policy, seed, args["task"], video=Path(video) if video else None,
                               ensemble=ensemble))
    env.close()
    return out
