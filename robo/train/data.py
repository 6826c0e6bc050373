"""Training data: the dataset's meta (fps, features, stats), a resumable order of batches, and
the batched loader the trainer (and benchmarks/train_throughput.py) iterate.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from robo.dataset.features import is_image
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


def cache_budget_bytes(cache_gb: float | None, cache_dir: Path | None = None) -> int:
    """train.loader.cache_gb in bytes; null: half the free disk under the cache folder, at most
    $ROBO_CACHE_MAX_GB (the cache folder's own limit)."""
    import os
    import shutil

    from robo.dataset.loader import default_cache_dir

    if cache_gb is not None:
        return int(cache_gb * 2**30)
    folder = Path(cache_dir or default_cache_dir())
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    return int(min(free / 2, float(os.environ.get("ROBO_CACHE_MAX_GB", "20")) * 2**30))


def windowed_dataset(root: str | Path, delta_timestamps: dict[str, list[float]], *,
                     image_size: tuple[int, int] | None = None, loader=None, cache_dir: Path | None = None):
    """The WindowedDataset of a LeRobot folder, decoding only the cameras the windows use, at the
    policy's `image_size`; `loader` (train.loader) chooses the frame cache or streaming."""
    from robo.console import warn
    from robo.dataset.loader import WindowedDataset

    cams = [k for k in delta_timestamps if is_image(k)]
    mode = loader.mode if loader is not None else "cache"
    workers = resolve_workers(loader.workers if loader is not None else None)
    if mode != "stream" and cams:
        probe = WindowedDataset(root, delta_timestamps=delta_timestamps, video_keys=cams, image_size=image_size,
                                cache=False)
        need, budget = probe.frame_cache_bytes(), cache_budget_bytes(loader.cache_gb if loader else None, cache_dir)
        if need > budget:
            if mode == "cache":
                raise RoboError(f"{root}: the frame cache needs {need / 2**30:.1f} GiB, over train.loader.cache_gb "
                                f"({budget / 2**30:.1f} GiB): raise it, or set train.loader.mode=stream")
            warn(f"frame cache would take {need / 2**30:.1f} GiB, over the budget of {budget / 2**30:.1f} GiB "
                 "(train.loader.cache_gb): streaming instead")
            mode = "stream"
    return WindowedDataset(root, delta_timestamps=delta_timestamps, video_keys=cams, image_size=image_size,
                           cache=mode != "stream", cache_dir=cache_dir, workers=workers)


def resolve_workers(workers: int | None) -> int:
    """train.loader.workers; null: one per core this process may use."""
    import os

    if workers is not None:
        return int(workers)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def train_batches(dataset: Dataset, loader, *, batch_size: int, seed: int, start_step: int, end_step: int,
                  rank: int = 0, world: int = 1):
    """The batches of steps [start_step, end_step) on this rank: streamed (a WindowedDataset
    without a frame cache) or gathered from the cache by a ResumableSampler's order."""
    workers = resolve_workers(loader.workers)
    if getattr(dataset, "cached", True):
        sampler = ResumableSampler(len(dataset), batch_size, seed, start_step, end_step, rank, world)
        # a WindowedDataset gathers in the prefetch thread: worker processes only pay for others
        return batch_loader(dataset, sampler, 0 if hasattr(dataset, "batch") else workers)
    from robo.dataset.stream import StreamingBatches

    return StreamingBatches(dataset, batch_size, seed, start_step, end_step, rank=rank, world=world,
                            workers=workers, segment_frames=loader.segment_frames,
                            shuffle_segments=loader.shuffle_segments)


class ResumableSampler(Sampler[list[int]]):
    """The sample indices of each training step, one fresh permutation per pass over the data.

    The stream is a pure function of (seed, position), so a run resumed at step s draws exactly
    the batches an uninterrupted run draws from step s on. Step s takes `batch_size * world`
    samples; rank r takes its own slice of them (DDP), so no DistributedSampler is needed.
    """

    def __init__(self, size: int, batch_size: int, seed: int, start_step: int, end_step: int,
                 rank: int = 0, world: int = 1):
        if size <= 0:
            raise RoboError("the training dataset is empty (no frame has a full window)")
        self.size, self.batch_size, self.seed = size, batch_size, seed
        self.start_step, self.end_step = start_step, end_step
        self.rank, self.world = rank, world
        self._perm_epoch, self._perm = -1, None

    def _index(self, position: int) -> int:
        epoch, offset = divmod(position, self.size)
        if epoch != self._perm_epoch:
            gen = torch.Generator().manual_seed(self.seed * 100_003 + epoch)
            self._perm, self._perm_epoch = torch.randperm(self.size, generator=gen).tolist(), epoch
        return self._perm[offset]

    def step_indices(self, step: int) -> list[int]:
        first = step * self.batch_size * self.world + self.rank * self.batch_size
        return [self._index(p) for p in range(first, first + self.batch_size)]

    def __iter__(self) -> Iterator[list[int]]:
        for step in range(self.start_step, self.end_step):
            yield self.step_indices(step)

    def __len__(self) -> int:
        return self.end_step - self.start_step


def batch_loader(dataset: Dataset, sampler: ResumableSampler, num_workers: int = 0) -> DataLoader:
    """One batch per step. A dataset with `batch(indices)` (WindowedDataset) gathers each batch
    in a few vectorised operations; any other torch Dataset goes item by item through the
    default collate (the reference path the fast one is tested against)."""
    # its own generator: worker seeds must not draw from the global RNG (resume equivalence)
    common = dict(num_workers=num_workers, persistent_workers=num_workers > 0, pin_memory=torch.cuda.is_available(),
                  generator=torch.Generator().manual_seed(sampler.seed))
    if hasattr(dataset, "batch"):
        return DataLoader(_Batched(dataset), batch_size=None, sampler=sampler, **common)
    return DataLoader(dataset, batch_sampler=sampler, **common)


class _Batched(Dataset):
    """`ds[indices]` is `ds.batch(indices)`: the DataLoader hands each sampler element over whole."""

    def __init__(self, dataset):
        self.dataset = dataset

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, indices):
        return self.dataset.batch(indices)


def prefetch(loader: DataLoader, on_wait: Callable[[float], None], ahead: int = 2) -> Iterator[Any]:
    """Iterate `loader` one batch ahead in a background thread; `on_wait(seconds)` gets the time
    the caller spent blocked on a batch. torch releases the GIL inside its kernels, so the next
    batch is gathered while the current step computes, also with num_workers=0."""
    q: queue.Queue = queue.Queue(maxsize=ahead)
    stop = threading.Event()
    done = object()

    def produce() -> None:
        try:
            for batch in loader:
                while not stop.is_set():
                    try:
                        q.put(batch, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            q.put(done)
        except BaseException as err:  # noqa: BLE001 - re-raised in the training loop
            q.put(err)

    thread = threading.Thread(target=produce, name="robo-prefetch", daemon=True)
    thread.start()
    try:
        while True:
            start = time.perf_counter()
            item = q.get()
            on_wait(time.perf_counter() - start)
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
