"""Training data: the dataset's meta (fps, features, stats) and a resumable sample order."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import torch
from torch.utils.data import Sampler

from robo.errors import RoboError


def read_meta(root: str | Path) -> tuple[float, dict[str, Any], dict[str, dict[str, np.ndarray]]]:
    """(fps, features, stats) from a LeRobot v3.0 folder's meta/info.json and meta/stats.json."""
    root = Path(root)
    info_path, stats_path = root / "meta" / "info.json", root / "meta" / "stats.json"
    if not info_path.is_file():
        raise RoboError(f"{info_path} not found: paths.dataset must be a LeRobot dataset (run the pipeline "
                        "up to `robo stats`)")
    if not stats_path.is_file():
        raise RoboError(f"{stats_path} not found: run `robo stats` to compute the normalisation statistics")
    try:
        info = json.loads(info_path.read_text())
        raw = json.loads(stats_path.read_text())
    except json.JSONDecodeError as err:
        raise RoboError(f"{root / 'meta'}: invalid JSON ({err})") from None
    stats = {key: {name: np.asarray(value, dtype=np.float64) for name, value in per.items()}
             for key, per in raw.items() if isinstance(per, dict)}
    return float(info["fps"]), dict(info["features"]), stats


class ResumableSampler(Sampler[int]):
    """A seeded stream of indices, one fresh permutation per pass over the data.

    The stream is a pure function of (seed, position), so a run resumed at step s draws exactly the
    samples an uninterrupted run draws from step s on. Each step takes `batch_size * world` samples;
    rank r takes its own slice (DDP), so no DistributedSampler is needed.
    """

    def __init__(self, size: int, batch_size: int, seed: int, start_step: int, end_step: int):
        if size <= 0:
            raise RoboError("the training dataset is empty (no frame has a full window)")
        self.size, self.batch_size, self.seed = size, batch_size, seed
        self.start_step, self.end_step = start_step, end_step
        self._perm_epoch, self._perm = -1, None

    def _dist(self) -> tuple[int, int]:
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            return torch.distributed.get_rank(), torch.distributed.get_world_size()
        return 0, 1

    def _index(self, position: int) -> int:
        epoch, offset = divmod(position, self.size)
        if epoch != self._perm_epoch:
            gen = torch.Generator().manual_seed(self.seed * 100_003 + epoch)
            self._perm, self._perm_epoch = torch.randperm(self.size, generator=gen).tolist(), epoch
        return self._perm[offset]

    def __iter__(self) -> Iterator[int]:
        rank, world = self._dist()
        per_step = self.batch_size * world
        for step in range(self.start_step, self.end_step):
            first = step * per_step + rank * self.batch_size
            for position in range(first, first + self.batch_size):
                yield self._index(position)

    def __len__(self) -> int:
        return (self.end_step - self.start_step) * self.batch_size


def windowed_dataset(root: str | Path, delta_timestamps: dict[str, list[float]]):
    """The dataset domain's WindowedDataset over a LeRobot folder, decoding only the cameras used."""
    try:
        from robo.dataset.loader import WindowedDataset
    except ImportError as err:  # the loader lands with the dataset issue
        raise RoboError(f"robo.dataset.loader is not available ({err}): install the dataset domain") from None
    cams = [k for k in delta_timestamps if k.startswith("observation.images.")]
    return WindowedDataset(root, delta_timestamps=delta_timestamps, image_transform=None, video_keys=cams)
