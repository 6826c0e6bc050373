"""A small in-memory stand-in for WindowedDataset: same item layout, synthetic episodes.

Used by tests and benchmarks that must not depend on a recorded dataset. Each episode moves a
point from start to goal around an obstacle, on the left or the right (a bimodal task like
`obstacle`); the action is the next state (absolute targets).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from robo.dataset.features import video_feature


def synthetic_features(state_dim: int = 4, action_dim: int = 2, cameras: tuple[str, ...] = (),
                       image_size: int = 32) -> dict[str, Any]:
    feats: dict[str, Any] = {
        "observation.state": {"dtype": "float32", "shape": [state_dim], "names": None},
        "action": {"dtype": "float32", "shape": [action_dim], "names": None},
    }
    for cam in cameras:
        feats[f"observation.images.{cam}"] = video_feature(image_size, image_size)
    return feats


class SyntheticWindows(Dataset):
    def __init__(self, features: dict[str, Any], delta_timestamps: dict[str, list[float]], fps: float = 30,
                 episodes: int = 8, length: int = 60, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.features, self.fps = features, fps
        self.delta = {k: [round(t * fps) for t in v] for k, v in delta_timestamps.items()}
        sd = features["observation.state"]["shape"][0]
        ad = features["action"]["shape"][0]
        self.cams = [k for k in features if k.startswith("observation.images.")]
        self.episodes = []
        for e in range(episodes):
            side = 1.0 if e % 2 == 0 else -1.0
            p = np.linspace(0, 1, length + 1)
            path = np.stack([p, side * np.sin(math.pi * p) * 0.5], -1)  # around the obstacle at (0.5, 0)
            path = path + rng.normal(0, 0.005, path.shape)
            state = np.zeros((length, sd), np.float32)
            state[:, : min(2, sd)] = path[:-1, : min(2, sd)]
            if sd > 2:
                state[:, 2:] = rng.normal(0, 0.1, (length, sd - 2))
            action = np.zeros((length, ad), np.float32)
            action[:, : min(2, ad)] = path[1:, : min(2, ad)]
            self.episodes.append({"state": state, "action": action})
        self.index = [(e, t) for e in range(episodes) for t in range(length)]
        self.tasks = "move the point to the goal"
        self.image_size = features[self.cams[0]]["shape"][0] if self.cams else 0

    def __len__(self) -> int:
        return len(self.index)

    def _image(self, state: np.ndarray) -> np.ndarray:
        """A blob at the point's position: the images carry the same information as the state."""
        s = self.image_size
        ys, xs = np.mgrid[0:s, 0:s] / (s - 1)
        cx, cy = state[0], 0.5 + state[1]
        blob = np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2) / 0.01)
        return np.stack([blob, 1 - blob, np.full_like(blob, 0.5)], 0).astype(np.float32)

    def __getitem__(self, i: int) -> dict[str, Any]:
        e, t = self.index[i]
        ep = self.episodes[e]
        n = len(ep["state"])
        item: dict[str, Any] = {}
        for key, deltas in self.delta.items():
            idx = np.array([t + d for d in deltas])
            pad = (idx < 0) | (idx >= n)
            idx = idx.clip(0, n - 1)  # padded frames repeat the episode's edge frame
            if key == "action":
                item[key] = torch.from_numpy(ep["action"][idx])
            elif key == "observation.state":
                item[key] = torch.from_numpy(ep["state"][idx])
            else:
                item[key] = torch.from_numpy(np.stack([self._image(ep["state"][j]) for j in idx]))
            item[f"{key}_is_pad"] = torch.from_numpy(pad)
        item.update(task=self.tasks, index=i, episode_index=e, frame_index=t)
        return item

    def stats(self) -> dict[str, dict[str, np.ndarray]]:
        out = {}
        for key, name in (("observation.state", "state"), ("action", "action")):
            x = np.concatenate([ep[name] for ep in self.episodes])
            out[key] = {"mean": x.mean(0), "std": x.std(0), "min": x.min(0), "max": x.max(0),
                        "count": np.array([len(x)])}
        for cam in self.cams:
            out[cam] = {"mean": np.full((3, 1, 1), 0.4), "std": np.full((3, 1, 1), 0.3),
                        "min": np.zeros((3, 1, 1)), "max": np.ones((3, 1, 1))}
        return out


def write_dataset(root, episodes: int = 6, length: int = 40, cameras: tuple[str, ...] = (), image_size: int = 32,
                  state_dim: int = 4, action_dim: int = 2, fps: int = 30, seed: int = 0):
    """Record the synthetic episodes as a real LeRobot v3.0 folder (parquet + MP4, with stats)."""
    from pathlib import Path

    from robo.dataset.writer import DatasetWriter

    feats = synthetic_features(state_dim, action_dim, cameras, image_size)
    source = SyntheticWindows(feats, {}, fps, episodes=episodes, length=length, seed=seed)
    with DatasetWriter.create(root, fps=fps, features=feats, robot_type="synthetic", video_codec="h264") as w:
        for e, ep in enumerate(source.episodes):
            for t in range(length):
                frame = {"observation.state": ep["state"][t], "action": ep["action"][t]}
                for cam in source.cams:
                    img = source._image(ep["state"][t]).transpose(1, 2, 0)
                    frame[cam] = (img * 255).round().astype(np.uint8)
                w.add_frame(frame, task=source.tasks)
            w.save_episode({"seed": seed + e, "side": "left" if e % 2 == 0 else "right"})
    return Path(root)
