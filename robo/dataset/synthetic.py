"""Small synthetic datasets (moving gradients, random-walk state) for tests and benchmarks."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robo.dataset.features import video_feature
from robo.dataset.writer import DatasetWriter


def features(cameras: tuple[str, ...] = ("top", "wrist"), size: int = 32, dim: int = 6) -> dict:
    names = [f"joint_{i}" for i in range(dim)]
    out = {
        "observation.state": {"dtype": "float32", "shape": [dim], "names": names},
        "action": {"dtype": "float32", "shape": [dim], "names": names},
    }
    for cam in cameras:
        out[f"observation.images.{cam}"] = video_feature(size, size)
    return out


def image(ep: int, i: int, cam: int, size: int) -> np.ndarray:
    """A smooth image that changes every frame (codec-friendly, so decoding stays close)."""
    yy, xx = np.mgrid[0:size, 0:size]
    r = (xx * 4 + i * 3 + ep * 20) % 256
    g = (yy * 4 + cam * 60) % 256
    b = np.full_like(xx, (i * 5 + ep * 7 + cam * 30) % 256)
    return np.stack([r, g, b], -1).astype(np.uint8)


def frame(ep: int, i: int, rng: np.random.Generator, cameras, size: int, dim: int) -> dict:
    out = {"observation.state": rng.normal(size=dim).astype(np.float32),
           "action": rng.normal(size=dim).astype(np.float32)}
    for c, cam in enumerate(cameras):
        out[f"observation.images.{cam}"] = image(ep, i, c, size)
    return out


def make_dataset(root, episodes: int = 3, frames: int = 20, cameras: tuple[str, ...] = ("top", "wrist"),
                 size: int = 32, dim: int = 6, fps: int = 30, codec: str = "libsvtav1", seed: int = 0,
                 tasks: tuple[str, ...] = ("reach the goal",), **writer_kwargs) -> Path:
    """Write a dataset; episode e uses tasks[e % len(tasks)] and metadata {"seed", "side"}."""
    rng = np.random.default_rng(seed)
    with DatasetWriter.create(root, fps=fps, features=features(cameras, size, dim), robot_type="synthetic",
                              video_codec=codec, **writer_kwargs) as w:
        for ep in range(episodes):
            n = frames if isinstance(frames, int) else frames[ep]
            for i in range(n):
                w.add_frame(frame(ep, i, rng, cameras, size, dim), task=tasks[ep % len(tasks)])
            w.save_episode({"seed": seed + ep, "side": "left" if ep % 2 == 0 else "right"})
    return Path(root)
