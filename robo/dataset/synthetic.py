"""Small synthetic LeRobot v3.0 datasets for tests and benchmarks, written by the real writer.

Two kinds of motion: `random` (random-walk state and action, gradient images that change every
frame: for the format and the loader) and `bimodal` (a point goes from start to goal around an
obstacle on the left or the right, like `obstacle`; the action is the next state and the camera
shows a blob at the point: for training).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from robo.dataset.features import ACTION, STATE, image_key, video_feature

MOTIONS = ("random", "bimodal")


def _hw(size: int | tuple[int, int]) -> tuple[int, int]:
    return (size, size) if isinstance(size, int) else (int(size[0]), int(size[1]))


def features(cameras: tuple[str, ...] = ("top", "wrist"), size: int | tuple[int, int] = 32, dim: int = 6,
             action_dim: int | None = None) -> dict:
    """`size`: square side or (height, width) of the cameras."""
    action_dim = action_dim or dim
    out = {
        STATE: {"dtype": "float32", "shape": [dim], "names": [f"joint_{i}" for i in range(dim)]},
        ACTION: {"dtype": "float32", "shape": [action_dim], "names": [f"joint_{i}" for i in range(action_dim)]},
    }
    for cam in cameras:
        out[image_key(cam)] = video_feature(*_hw(size))
    return out


def image(ep: int, i: int, cam: int, size: int | tuple[int, int]) -> np.ndarray:
    """A smooth image that changes every frame (codec-friendly, so decoding stays close)."""
    h, w = _hw(size)
    yy, xx = np.mgrid[0:h, 0:w]
    r = (xx * 4 + i * 3 + ep * 20) % 256
    g = (yy * 4 + cam * 60) % 256
    b = np.full_like(xx, (i * 5 + ep * 7 + cam * 30) % 256)
    return np.stack([r, g, b], -1).astype(np.uint8)


def frame(ep: int, i: int, rng: np.random.Generator, cameras, size: int, dim: int) -> dict:
    """One `random` frame."""
    out = {STATE: rng.normal(size=dim).astype(np.float32), ACTION: rng.normal(size=dim).astype(np.float32)}
    for c, cam in enumerate(cameras):
        out[image_key(cam)] = image(ep, i, c, size)
    return out


def blob(point: np.ndarray, size: int | tuple[int, int]) -> np.ndarray:
    """uint8 HxWx3: a bright blob where the point is, so the image carries what the state does."""
    h, w = _hw(size)
    ys, xs = np.mgrid[0:h, 0:w] / np.array([max(h - 1, 1), max(w - 1, 1)])[:, None, None]
    b = np.exp(-((xs - point[0]) ** 2 + (ys - 0.5 - point[1]) ** 2) / 0.01)
    rgb = np.stack([b, 1 - b, np.full_like(b, 0.5)], -1)
    return (rgb * 255).round().astype(np.uint8)


def bimodal_episode(ep: int, length: int, rng: np.random.Generator, dim: int, action_dim: int):
    """(state (T, dim), action (T, action_dim)) around the obstacle at (0.5, 0): left on even
    episodes, right on odd ones."""
    side = 1.0 if ep % 2 == 0 else -1.0
    p = np.linspace(0, 1, length + 1)
    path = np.stack([p, side * np.sin(math.pi * p) * 0.5], -1) + rng.normal(0, 0.005, (length + 1, 2))
    state = np.zeros((length, dim), np.float32)
    state[:, : min(2, dim)] = path[:-1, : min(2, dim)]
    if dim > 2:
        state[:, 2:] = rng.normal(0, 0.1, (length, dim - 2))
    action = np.zeros((length, action_dim), np.float32)
    action[:, : min(2, action_dim)] = path[1:, : min(2, action_dim)]
    return state, action


def make_dataset(root, episodes: int = 3, frames: int | list[int] = 20, cameras: tuple[str, ...] = ("top", "wrist"),
                 size: int | tuple[int, int] = 32, dim: int = 6, action_dim: int | None = None, fps: int = 30,
                 codec: str = "libsvtav1", seed: int = 0, tasks: tuple[str, ...] = ("reach the goal",),
                 motion: str = "random", **writer_kwargs) -> Path:
    """Write a dataset; episode e uses tasks[e % len(tasks)] and metadata {"seed", "side"}.
    `frames` is per episode when a list."""
    from robo.dataset.writer import DatasetWriter

    if motion not in MOTIONS:
        raise ValueError(f"motion {motion!r}: one of {MOTIONS}")
    action_dim = action_dim or dim
    rng = np.random.default_rng(seed)
    with DatasetWriter.create(root, fps=fps, features=features(cameras, size, dim, action_dim),
                              robot_type="synthetic", video_codec=codec, **writer_kwargs) as w:
        for ep in range(episodes):
            n = frames if isinstance(frames, int) else frames[ep]
            if motion == "bimodal":
                state, action = bimodal_episode(ep, n, rng, dim, action_dim)
            for i in range(n):
                if motion == "random":
                    row = frame(ep, i, rng, cameras, size, dim)
                    if action_dim != dim:
                        row[ACTION] = rng.normal(size=action_dim).astype(np.float32)
                else:
                    row = {STATE: state[i], ACTION: action[i],
                           **{image_key(cam): blob(state[i], size) for cam in cameras}}
                w.add_frame(row, task=tasks[ep % len(tasks)])
            w.save_episode({"seed": seed + ep, "side": "left" if ep % 2 == 0 else "right"})
    return Path(root)
