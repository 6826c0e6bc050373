"""Fast windowed training loader with LeRobot's `delta_timestamps` semantics.

Each video file is decoded once into a uint8 frame cache aligned with the global frame index:
an in-RAM array when small (<= RAM_CACHE_BYTES), else a memory-mapped .npy under the cache
dir ($ROBO_CACHE_DIR, default ~/.cache/robo/frames; keyed by the video files' path, size and
mtime and the episodes' timestamps; least recently used files pruned beyond
$ROBO_CACHE_MAX_GB). Parquet columns are contiguous numpy arrays. A sample or a batch is then a
few numpy gathers (one code path, `WindowedDataset._gather`), no decoding.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import zlib
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from robo import atomic
from robo.dataset import layout
from robo.dataset.features import PAD_SUFFIX
from robo.dataset.reader import DatasetMeta, load_columns
from robo.errors import RoboError

# Frame caches up to this size live in RAM (in_memory=None); larger ones are .npy memmaps.
RAM_CACHE_BYTES = 256 * 2**20


def prune_cache(folder: Path, keep: Path, max_bytes: int | None = None) -> None:
    """Delete the least recently used cache files while the folder exceeds its budget
    ($ROBO_CACHE_MAX_GB, default 20)."""
    if max_bytes is None:
        max_bytes = int(float(os.environ.get("ROBO_CACHE_MAX_GB", "20")) * 2**30)
    files = [(p.stat().st_atime, p.stat().st_size, p) for p in folder.glob("*.npy")]
    total = sum(f[1] for f in files)
    for _, size, p in sorted(files):
        if total <= max_bytes:
            break
        if p != keep:
            p.unlink(missing_ok=True)  # a process still mapping it keeps its pages
            p.with_suffix(".json").unlink(missing_ok=True)
            total -= size


def default_cache_dir() -> Path:
    return Path(os.environ.get("ROBO_CACHE_DIR", Path.home() / ".cache" / "robo")) / "frames"


def delta_indices(delta_timestamps: dict[str, list[float]], fps: int, tolerance_s: float,
                  features: dict) -> dict[str, np.ndarray]:
    """Offsets in frames; RoboError for unknown keys or offsets that are not multiples of 1/fps."""
    out = {}
    for key, deltas in (delta_timestamps or {}).items():
        if key not in features:
            raise RoboError(f"delta_timestamps: unknown feature {key!r} (features: {', '.join(features)})")
        idx = []
        for d in deltas:
            k = round(float(d) * fps)
            if abs(k / fps - float(d)) > tolerance_s:
                raise RoboError(f"delta_timestamps[{key!r}]: {d} s is not a multiple of 1/fps = {1 / fps:.6f} s "
                                f"within tolerance_s={tolerance_s} (nearest: {k / fps:.6f})")
            idx.append(k)
        out[key] = np.asarray(idx, np.int64)
    return out


class FrameCache:
    """uint8 (total_frames, C, H, W) array of one camera, rows in global-index order.

    Channel-first so that a sample converts to float with one contiguous numpy multiply
    (torch's multi-threaded conversion of small tensors is slow on a busy machine)."""

    @staticmethod
    def build(meta: DatasetMeta, key: str, timestamps: np.ndarray, cache_dir: Path | None,
              in_memory: bool, size: tuple[int, int] | None = None) -> np.ndarray:
        """Decode camera `key` into the cache; `size` (height, width): scaled while decoding
        (robo.dataset.video.to_rgb), so the cache costs what the policy's input costs."""
        from robo.dataset.video import iter_frames

        h, w, c = meta.features[key]["shape"]
        h, w = (int(size[0]), int(size[1])) if size else (h, w)
        total = meta.total_frames
        files: dict[Path, list[int]] = {}
        for ep in range(meta.total_episodes):
            files.setdefault(meta.video_file(ep, key), []).append(ep)
        target = None
        if not in_memory:
            sig = [[str(p.resolve()), p.stat().st_size, p.stat().st_mtime_ns] for p in files if p.exists()]
            sig.append([[e["dataset_from_index"], e[f"videos/{key}/from_timestamp"]] for e in meta.episodes])
            sig.append(hashlib.sha256(np.ascontiguousarray(timestamps).tobytes()).hexdigest())
            sig.append([h, w])
            digest = hashlib.sha256(json.dumps(sig).encode()).hexdigest()[:24]
            target = Path(cache_dir or default_cache_dir()) / f"{digest}-{key}.npy"
            arr = _load_checked(target, (total, c, h, w))
            if arr is not None:
                return arr
        out = np.zeros((total, c, h, w), np.uint8) if in_memory else None
        if target is not None:
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
            out = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=(total, c, h, w))
        for path, eps in files.items():
            if not path.exists():
                raise RoboError(f"{path}: video file missing")
            # File frame position -> global row, then decode straight into the cache: memory
            # stays one frame, whatever the size of the video file.
            rows: dict[int, int] = {}
            for ep in eps:
                e = meta.episodes[ep]
                lo, hi = int(e["dataset_from_index"]), int(e["dataset_to_index"])
                want = np.round((e[f"videos/{key}/from_timestamp"] + timestamps[lo:hi]) * meta.fps).astype(np.int64)
                rows.update(zip(want.tolist(), range(lo, hi), strict=True))
            filled = 0
            for t, img in iter_frames(path, (h, w)):
                row = rows.get(int(round(t * meta.fps)))
                if row is not None:
                    out[row] = img.transpose(2, 0, 1)
                    filled += 1
            if filled != len(rows):
                raise RoboError(f"{path}: {len(rows) - filled} frames of its episodes are missing from "
                                "the video (run robo validate)")
        if target is not None:
            out.flush()
            del out
            # durable, then the manifest: a cache without its manifest (a crash before it) or
            # whose bytes no longer match it (torn, truncated) is rebuilt, never read
            atomic.commit(tmp, target)
            atomic.write_json(target.with_suffix(".json"), {"shape": [total, c, h, w], "bytes": target.stat().st_size,
                                                            "crc32": _crc32(target)})
            prune_cache(target.parent, keep=target)
            return np.load(target, mmap_mode="r")
        return out


def _crc32(path: Path) -> str:
    crc = 0
    with open(path, "rb") as f:
        while block := f.read(16 * 2**20):
            crc = zlib.crc32(block, crc)
    return f"{crc:08x}"


def _load_checked(target: Path, shape: tuple[int, ...]) -> np.ndarray | None:
    """The cached frames if the file is whole (its manifest's shape, size and CRC-32), else None."""
    manifest = target.with_suffix(".json")
    if not target.exists() or not manifest.exists():
        return None
    try:
        doc = json.loads(manifest.read_text())
        whole = (doc["shape"] == list(shape) and doc["bytes"] == target.stat().st_size
                 and doc["crc32"] == _crc32(target))
    except (OSError, ValueError, KeyError):
        whole = False
    if not whole:
        from robo.console import warn

        warn(f"frame cache {target.name} does not match its manifest (torn or stale); "
                      "decoding again")
        return None
    return np.load(target, mmap_mode="r")


class Kind(StrEnum):
    """Where a field's values come from."""
    FLOAT = "float"  # a numeric feature: its float32 copy
    IMAGE = "image"  # a camera: its uint8 frame cache, scaled to float32 [0, 1]
    RAW = "raw"      # any other column (timestamp, frame_index, ...), as stored


class Field(NamedTuple):
    """One output key: windowed (`offsets` in frames) or the current frame only."""
    key: str
    kind: Kind
    data: np.ndarray
    offsets: np.ndarray | None = None
    pad_key: str | None = None
    # Clamped window indices and pad mask per global frame, or None where too large to keep.
    table: tuple[np.ndarray, np.ndarray] | None = None


def _slot(locate: Callable[[np.ndarray], np.ndarray], rows) -> np.ndarray:
    """Rows -> their places in a decoded buffer; every row must be there."""
    q = locate(np.asarray(rows))
    if (np.asarray(q) < 0).any():
        raise RuntimeError("a streamed batch needs frames its buffer does not hold")  # a bug, not bad input
    return q


INDEX_KEYS = ("index", "episode_index", "frame_index", "task_index")
TABLE_BYTES = 64 * 2**20  # precompute a window table while it takes at most this much


class WindowedDataset(torch.utils.data.Dataset):
    """Items: windowed keys -> (T, ...) float32 tensors (images (T, C, H, W) in [0, 1]),
    `<key>_is_pad` bool (T,), other features at the current frame, "task" str, and the indices.

    `image_size` (height, width): camera frames are scaled to it while decoding. `cache=False`
    builds no frame cache: the images then come from a decoded buffer passed to `gather`
    (robo.dataset.stream, for datasets whose cache would not fit)."""

    def __init__(self, root, delta_timestamps: dict[str, list[float]] | None = None,
                 image_transform: Callable | None = None, tolerance_s: float = 1e-4,
                 cache_dir: str | Path | None = None, in_memory: bool | None = None,
                 video_keys: list[str] | None = None, episodes: list[int] | None = None,
                 image_size: tuple[int, int] | None = None, cache: bool = True, workers: int = 1):
        self.meta = DatasetMeta(root)
        if self.meta.total_episodes == 0:
            raise RoboError(f"{self.meta.root}: the dataset has no episodes")
        # Optional subset of episodes (e.g. a validation split): items map to their frames.
        self._items: np.ndarray | None = None
        self.episodes = list(range(self.meta.total_episodes)) if episodes is None else [int(e) for e in episodes]
        if episodes is not None:
            self._items = self._episode_rows(self.episodes)
        self.fps = self.meta.fps
        self.tolerance_s = tolerance_s
        self.image_transform = image_transform
        self.delta = delta_indices(delta_timestamps or {}, self.fps, tolerance_s, self.meta.features)
        self.columns = load_columns(self.meta)
        n = self.meta.total_frames
        # meta.total_frames sums the episodes on every call: far too slow for each item
        self._len = n if self._items is None else len(self._items)
        self._start = np.zeros(n, np.int64)
        self._end = np.zeros(n, np.int64)
        for e in self.meta.episodes:
            lo, hi = int(e["dataset_from_index"]), int(e["dataset_to_index"])
            self._start[lo:hi], self._end[lo:hi] = lo, hi
        # Video keys the items carry (all by default); their frames are cached once.
        self.video_keys = list(self.meta.video_keys if video_keys is None else video_keys)
        for key in self.delta:
            if key not in self.video_keys and key not in self.columns:
                raise RoboError(f"delta_timestamps: {key!r} is neither a data column nor among "
                                f"video_keys {self.video_keys}")
        self.image_size = (int(image_size[0]), int(image_size[1])) if image_size else None
        if in_memory is None:  # auto: small caches in RAM, large ones memory-mapped from disk
            in_memory = self.frame_cache_bytes() <= RAM_CACHE_BYTES
        self.in_memory, self.cached = in_memory, cache
        self.frames = self._build_caches(cache_dir and Path(cache_dir), workers) if cache else {}
        float_keys = [k for k in layout.numeric_keys(self.meta.features) if k not in layout.DEFAULT_FEATURES]
        # float32 copies once, so a sample only gathers (no per-sample dtype conversion).
        f32 = {k: np.ascontiguousarray(self.columns[k], np.float32) for k in float_keys}
        self._tasks = self.meta.tasks
        # One (n, 4) table: a sample's four ints come out in one indexing and one tolist.
        self._ids = np.stack([self.columns[k] for k in INDEX_KEYS], 1).astype(np.int64)
        self._timestamps = self.columns["timestamp"]
        tables: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._fields: list[Field] = []
        for key, offs in self.delta.items():
            kind, data = ((Kind.IMAGE, self.frames.get(key)) if key in self.video_keys else
                          (Kind.FLOAT, f32[key]) if key in f32 else (Kind.RAW, self.columns[key]))
            sig = tuple(offs.tolist())  # keys with the same offsets share a table
            if sig not in tables and n * len(offs) * 9 <= TABLE_BYTES:
                tables[sig] = self._clamp(np.arange(n), offs)
            self._fields.append(Field(key, kind, data, offs, key + PAD_SUFFIX, tables.get(sig)))
        self._fields += [Field(k, Kind.FLOAT, f32[k]) for k in float_keys if k not in self.delta]
        self._fields += [Field(k, Kind.IMAGE, self.frames.get(k)) for k in self.video_keys if k not in self.delta]

    def __len__(self) -> int:
        return self._len

    def _episode_rows(self, episodes: list[int]) -> np.ndarray:
        bad = [e for e in episodes if not 0 <= e < self.meta.total_episodes]
        if bad:
            raise RoboError(f"episodes {bad[:5]} do not exist (the dataset has {self.meta.total_episodes})")
        rows = [np.arange(self.meta.episodes[e]["dataset_from_index"], self.meta.episodes[e]["dataset_to_index"])
                for e in episodes]
        return np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, np.int64)

    def subset(self, episodes: list[int]) -> WindowedDataset:
        """The same dataset restricted to `episodes`, sharing its columns and frame cache (a
        training / validation split costs no second cache)."""
        view = copy.copy(self)
        view.episodes = [int(e) for e in episodes]
        view._items = self._episode_rows(view.episodes)
        view._len = len(view._items)
        return view

    def _build_caches(self, cache_dir: Path | None, workers: int) -> dict[str, np.ndarray]:
        """Each camera's frame cache; cameras decode in parallel threads (PyAV releases the GIL)."""
        def build(key: str) -> np.ndarray:
            return FrameCache.build(self.meta, key, self.columns["timestamp"], cache_dir, self.in_memory,
                                    self.image_size)

        if workers <= 1 or len(self.video_keys) <= 1:
            return {k: build(k) for k in self.video_keys}
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(workers, len(self.video_keys))) as pool:
            return dict(zip(self.video_keys, pool.map(build, self.video_keys), strict=True))

    def frame_shape(self, key: str) -> tuple[int, int, int]:
        """(C, H, W) of camera `key`'s frames as this dataset yields them."""
        h, w, c = self.meta.features[key]["shape"]
        return (int(c), *(self.image_size or (int(h), int(w))))

    def frame_cache_bytes(self) -> int:
        """What the frame cache of this dataset's cameras takes (built or not)."""
        return sum(self.meta.total_frames * int(np.prod(self.frame_shape(k))) for k in self.video_keys)

    @property
    def cache_bytes(self) -> int:
        return int(sum(a.nbytes for a in self.frames.values()))

    def _clamp(self, rows: int | np.ndarray, offs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Window indices of global `rows` (an int or an array), clamped to their episodes, and
        the pad mask."""
        q = np.asarray(rows)[..., None] + offs
        start, end = self._start[rows][..., None], self._end[rows][..., None]
        return np.minimum(np.maximum(q, start), end - 1), (q < start) | (q >= end)

    def _gather(self, rows: int | np.ndarray, images: dict[str, tuple[np.ndarray, Callable]] | None = None,
                ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """The samples at global `rows`: (arrays by output key, the INDEX_KEYS (..., 4) int64,
        the timestamps). An array of rows gives a leading batch axis, an int one sample
        without it. The arrays by key are never views of the dataset's own arrays.
        `images`: camera -> (decoded frames, rows -> their places in them), instead of the cache."""
        one = type(rows) is int  # basic indexing: the cheapest for one sample, but it gives views
        out: dict[str, np.ndarray] = {}
        for key, kind, data, offsets, pad_key, table in self._fields:
            slots = None
            if kind is Kind.IMAGE and data is None:
                if images is None or key not in images:
                    raise RoboError(f"{self.meta.root}: opened without a frame cache (streaming); its images "
                                    "come through robo.dataset.stream.StreamingBatches")
                data, slots = images[key]
            if offsets is None:
                x = data[rows] if slots is None else data.take(_slot(slots, rows), 0)
                if one and kind is not Kind.IMAGE:
                    x = x.copy()
            else:
                if table is None:
                    q, pad = self._clamp(rows, offsets)
                else:
                    q, pad = table[0][rows], table[1][rows]
                    if one:
                        pad = pad.copy()
                out[pad_key] = pad
                # take: several times cheaper than fancy indexing on small windows
                x = data.take(q if slots is None else _slot(slots, q), 0)
            if kind is Kind.IMAGE:
                # numpy, not torch: torch's multi-threaded conversion of small tensors is slow
                # on a busy machine.
                x = np.multiply(x, np.float32(1.0 / 255.0), out=np.empty(x.shape, np.float32))
            out[key] = x
        return out, self._ids[rows], self._timestamps[rows]

    def _rows(self, indices) -> np.ndarray:
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        n = len(self)
        if len(idx) and (idx.min() < -n or idx.max() >= n):
            raise IndexError(f"batch indices out of range 0..{n - 1}")
        idx = np.where(idx < 0, idx + n, idx)
        return idx if self._items is None else self._items[idx]

    def batch(self, indices) -> dict:
        """A whole batch in a few vectorised gathers: the same tensors as collating the items
        (windowed keys (B, T, ...), pads (B, T), ints (B,) int64, timestamp (B,) float32,
        "task" a list of str). Much faster than per-item access plus torch's collate."""
        return self.batch_at(self._rows(indices))

    def batch_at(self, rows: np.ndarray, images: dict[str, tuple[np.ndarray, Callable]] | None = None) -> dict:
        """`batch` of global frame rows; `images` as in `_gather` (a streamed buffer)."""
        arrays, ids, ts = self._gather(np.asarray(rows, np.int64), images)
        out = {k: torch.from_numpy(v) for k, v in arrays.items()}
        if self.image_transform is not None:
            for key in self.video_keys:
                if len(out[key]):
                    out[key] = torch.stack([self.image_transform(x) for x in out[key]])
        out.update(zip(INDEX_KEYS, map(torch.from_numpy, ids.T.copy()), strict=False))
        out["timestamp"] = torch.from_numpy(ts.astype(np.float32, copy=False))
        out["task"] = [self._tasks[t] for t in out["task_index"].tolist()]
        return out

    def __getitem__(self, i) -> dict:
        """One sample (an int) or a batch (a list / array of ints, see `batch`). In a sample,
        index/episode_index/frame_index/task_index are Python ints and timestamp a float (the
        default collate turns them into the same batch tensors as LeRobot's)."""
        if type(i) is not int:
            if not isinstance(i, (int, np.integer)) and not (torch.is_tensor(i) and i.ndim == 0):
                return self.batch(i)
            i = int(i)
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"sample {i} out of range 0..{n - 1}")
        if self._items is not None:
            i = int(self._items[i])
        arrays, ids, ts = self._gather(i)
        from_numpy = torch.from_numpy
        item = {k: from_numpy(v) for k, v in arrays.items()}
        if self.image_transform is not None:
            for key in self.video_keys:
                item[key] = self.image_transform(item[key])
        item.update(zip(INDEX_KEYS, ids.tolist(), strict=False))
        item["timestamp"] = float(ts)
        item["task"] = self._tasks[item["task_index"]]
        return item


def make_loader(ds: WindowedDataset, batch_size: int, shuffle: bool = True, drop_last: bool = False,
                num_workers: int = 0, generator: torch.Generator | None = None,
                sampler=None) -> torch.utils.data.DataLoader:
    """A DataLoader that fetches whole batches with `ds.batch` (no per-item collate)."""
    base = sampler
    if base is None:
        data = torch.utils.data
        base = data.RandomSampler(ds, generator=generator) if shuffle else data.SequentialSampler(ds)
    batches = torch.utils.data.BatchSampler(base, batch_size, drop_last)
    return torch.utils.data.DataLoader(ds, batch_size=None, sampler=batches, num_workers=num_workers,
                                       persistent_workers=num_workers > 0)
