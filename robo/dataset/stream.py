"""Streaming training batches: bounded memory and no frame cache on disk (train.loader.mode=stream).

For datasets whose decoded frames would not fit the cache budget. Each episode is cut into
segments of about `segment_frames` frames, starting at key frames; a segment is decoded in one
forward run from its key frame, so each compressed frame is decoded about once per epoch
instead of once per sample.

Sampling law (chunked shuffling). Epoch e shuffles the segments (seed, e), cuts the shuffled
list into chunks of `shuffle_segments` segments and shuffles the windows within each chunk
(seed, e, chunk). Rank r of `world` takes chunks r, r + world, ... of the sequence of all
epochs' chunks, so ranks read disjoint shards and the union of one epoch's chunks holds every
window exactly once. A batch is the next `batch_size` windows of its rank's stream, so it draws
from one or two chunks: windows from neighbouring frames of a segment are more likely to share
a batch than under a full shuffle (with 32 segments per chunk and batch 64, about 28 distinct
segments per batch instead of about 60). Larger chunks shuffle better and hold more decoded
frames in memory: 3 chunks per camera (the one being read, the next one and the one decoding).

The stream is a pure function of (seed, rank, world, segments): a run resumed at step s gets
exactly the batches an uninterrupted one gets from s on, whatever the number of decoding threads.
"""

from __future__ import annotations

import itertools
import threading
from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import NamedTuple

import numpy as np
import torch

from robo.errors import RoboError


class Segments(NamedTuple):
    """Per segment: the windows it serves (global rows [sample_lo, sample_hi)) and the frames
    it decodes for them ([frame_lo, frame_hi)), all within one episode."""
    sample_lo: np.ndarray
    sample_hi: np.ndarray
    frame_lo: np.ndarray
    frame_hi: np.ndarray

    @property
    def sizes(self) -> np.ndarray:
        return self.sample_hi - self.sample_lo


def image_offsets(ds) -> tuple[int, int]:
    """(earliest, latest) frame offset of any camera window (0, 0 for current-frame cameras)."""
    offs = [ds.delta[k] for k in ds.video_keys if k in ds.delta]
    lo = min([0, *[int(o.min()) for o in offs]])
    hi = max([0, *[int(o.max()) for o in offs]])
    return lo, hi


def segments(ds, segment_frames: int, keyframes: dict[int, np.ndarray] | None = None) -> Segments:
    """Cut `ds`'s episodes into segments; a window belongs to the segment holding the first frame
    it reads (clamped to its episode), so a segment decodes forward from its first frame only.
    `keyframes`: episode -> the global rows where every camera has a key frame (boundaries are
    chosen among them; any row where absent)."""
    lo_off, hi_off = image_offsets(ds)
    out: list[tuple[int, int, int, int]] = []
    for ep in ds.episodes:
        e = ds.meta.episodes[ep]
        e_lo, e_hi = int(e["dataset_from_index"]), int(e["dataset_to_index"])
        if e_hi <= e_lo:
            continue
        cand = np.arange(e_lo, e_hi) if keyframes is None else np.asarray(keyframes.get(ep, []), np.int64)
        cuts = [e_lo]
        for row in cand:
            if row - cuts[-1] >= segment_frames and e_hi - row >= max(1, segment_frames // 2):
                cuts.append(int(row))
        cuts.append(e_hi)
        rows = np.arange(e_lo, e_hi)
        first = np.clip(rows + lo_off, e_lo, e_hi - 1)  # the first frame each window reads
        for a, b in itertools.pairwise(cuts):
            mine = rows[(first >= a) & (first < b)]
            if len(mine):
                last = int(min(mine[-1] + hi_off, e_hi - 1))
                out.append((int(mine[0]), int(mine[-1]) + 1, a, last + 1))
    if not out:
        raise RoboError(f"{ds.meta.root}: no frames to stream")
    cols = np.asarray(out, np.int64).T
    return Segments(*cols)


def episode_keyframes(ds) -> dict[int, np.ndarray]:
    """Episode -> global rows that are key frames in every camera's file (from packets only)."""
    from robo.dataset.video import keyframe_positions

    fps, ts = ds.meta.fps, ds.columns["timestamp"]
    per_file: dict = {}
    out: dict[int, np.ndarray] = {}
    for ep in ds.episodes:
        e = ds.meta.episodes[ep]
        lo, hi = int(e["dataset_from_index"]), int(e["dataset_to_index"])
        common = None
        for key in ds.video_keys:
            path = ds.meta.video_file(ep, key)
            if path not in per_file:
                per_file[path] = set(keyframe_positions(path, fps).tolist())
            pos = np.round((e[f"videos/{key}/from_timestamp"] + ts[lo:hi]) * fps).astype(np.int64)
            rows = {lo + i for i, p in enumerate(pos.tolist()) if p in per_file[path]}
            common = rows if common is None else common & rows
        out[ep] = np.asarray(sorted(common or ()), np.int64)
    return out


class StreamOrder:
    """The windows of each step of one rank: chunks of shuffled segments, windows shuffled
    within a chunk (see the module's sampling law)."""

    def __init__(self, segs: Segments, shuffle_segments: int, batch_size: int, seed: int,
                 rank: int = 0, world: int = 1):
        if shuffle_segments < 1 or batch_size < 1:
            raise RoboError("train.loader.shuffle_segments and train.batch_size must be >= 1")
        self.segs, self.k, self.batch_size, self.seed = segs, shuffle_segments, batch_size, seed
        self.rank, self.world = rank, world
        self.per_epoch = -(-len(segs.sizes) // shuffle_segments)
        self._perm: tuple[int, np.ndarray] | None = None

    def _epoch_perm(self, epoch: int) -> np.ndarray:
        if self._perm is None or self._perm[0] != epoch:
            gen = torch.Generator().manual_seed(self.seed * 100_003 + epoch)
            self._perm = (epoch, torch.randperm(len(self.segs.sizes), generator=gen).numpy())
        return self._perm[1]

    def chunk_segments(self, n: int) -> np.ndarray:
        """Segment ids of this rank's n-th chunk."""
        g = self.rank + n * self.world
        epoch, j = divmod(g, self.per_epoch)
        return np.sort(self._epoch_perm(epoch)[j * self.k:(j + 1) * self.k])

    def chunk_windows(self, n: int) -> np.ndarray:
        """Global rows of this rank's n-th chunk, in their shuffled order."""
        ids = self.chunk_segments(n)
        rows = np.concatenate([np.arange(self.segs.sample_lo[i], self.segs.sample_hi[i]) for i in ids])
        g = self.rank + n * self.world
        gen = torch.Generator().manual_seed((self.seed * 100_003 + g) * 2 + 1)
        return rows[torch.randperm(len(rows), generator=gen).numpy()]

    def locate(self, step: int) -> tuple[int, int]:
        """(chunk n, offset in it) of the first window of `step`."""
        position, n = step * self.batch_size, 0
        sizes = self.segs.sizes
        while True:
            size = int(sizes[self.chunk_segments(n)].sum())
            if position < size:
                return n, position
            position -= size
            n += 1


class StreamingBatches:
    """Batches (as WindowedDataset.batch) for steps [start_step, end_step) of one rank, decoded
    by `workers` threads into a ring of chunk buffers; iterate once."""

    def __init__(self, ds, batch_size: int, seed: int, start_step: int, end_step: int, *, rank: int = 0,
                 world: int = 1, workers: int = 1, segment_frames: int = 32, shuffle_segments: int = 32):
        if ds.cached:
            raise RoboError("StreamingBatches reads a WindowedDataset opened with cache=False")
        self.ds, self.start_step, self.end_step = ds, start_step, end_step
        self.workers = max(1, int(workers))
        self.segs = segments(ds, segment_frames, episode_keyframes(ds) if ds.video_keys else None)
        self.order = StreamOrder(self.segs, shuffle_segments, batch_size, seed, rank, world)
        spans = np.sort(self.segs.frame_hi - self.segs.frame_lo)[::-1]
        self.capacity = int(spans[:shuffle_segments].sum())  # frames of the largest possible chunk
        # Chunk buffers held at once: the one being read, those a batch spans (several when
        # chunks are smaller than a batch; one short chunk per epoch), the one decoding ahead.
        smallest = int(np.sort(self.segs.sizes)[:shuffle_segments].sum())
        self.ring = 4 + -(-batch_size // max(1, smallest))

    def __len__(self) -> int:
        return self.end_step - self.start_step

    @property
    def buffer_bytes(self) -> int:
        return self.ring * self.capacity * sum(int(np.prod(self.ds.frame_shape(k))) for k in self.ds.video_keys)

    def __iter__(self) -> Iterator[dict]:
        ds, order, b = self.ds, self.order, self.order.batch_size
        keys = ds.video_keys
        total = ds.meta.total_frames
        ring = self.ring
        slabs = {k: np.empty((ring * self.capacity, *ds.frame_shape(k)), np.uint8) for k in keys}
        maps = np.full((ring, total), -1, np.int32)  # ring slot -> each global row's place in the slabs
        local = threading.local()
        opened: list = []
        lock = threading.Lock()
        pool = ThreadPoolExecutor(self.workers, thread_name_prefix="robo-decode") if keys else None
        jobs: dict[int, list[Future]] = {}
        held = [0] * ring  # windows still to be read from each slot

        def decoder(path):
            from robo.dataset.video import RangeDecoder

            cache = getattr(local, "decoders", None)
            if cache is None:
                cache = local.decoders = {}
            if path not in cache:
                cache[path] = RangeDecoder(path, ds.meta.fps, ds.image_size)
                with lock:
                    opened.append(cache[path])
            return cache[path]

        def decode(key: str, seg: int, base: int) -> None:
            lo, hi = int(self.segs.frame_lo[seg]), int(self.segs.frame_hi[seg])
            ep = int(ds.columns["episode_index"][lo])
            e = ds.meta.episodes[ep]
            pos = np.round((e[f"videos/{key}/from_timestamp"] + ds.columns["timestamp"][lo:hi]) * ds.meta.fps)
            pos = pos.astype(np.int64)
            where = {p: base + i for i, p in enumerate(pos.tolist())}
            path = ds.meta.video_file(ep, key)
            filled = 0
            for p, img in decoder(path).frames(int(pos.min()), int(pos.max())):
                at = where.get(p)
                if at is not None:
                    slabs[key][at] = img.transpose(2, 0, 1)
                    filled += 1
            if filled != len(where):
                raise RoboError(f"{path}: {len(where) - filled} frames of episode {ep} are missing from the "
                                "video (run robo validate)")

        def submit(n: int) -> np.ndarray:
            slot = n % ring
            maps[slot].fill(-1)
            base, futures = slot * self.capacity, []
            for seg in order.chunk_segments(n):
                lo, hi = int(self.segs.frame_lo[seg]), int(self.segs.frame_hi[seg])
                maps[slot, lo:hi] = np.arange(base, base + hi - lo)
                futures += [pool.submit(decode, k, int(seg), base) for k in keys] if pool else []
                base += hi - lo
            jobs[n] = futures
            return order.chunk_windows(n)

        n, offset = order.locate(self.start_step)
        rows: deque = deque()  # (rows, slot) runs of windows still to be read
        pending_n = n
        windows = {}

        def ensure(m: int) -> None:
            nonlocal pending_n
            while pending_n <= m:
                if held[pending_n % ring]:
                    return  # its slot still holds windows to read: decode it later
                windows[pending_n] = submit(pending_n)
                held[pending_n % ring] = len(windows[pending_n])
                pending_n += 1

        try:
            ensure(n + 1)
            first = windows.pop(n)[offset:]
            held[n % ring] = len(first)
            for f in jobs.pop(n):
                f.result()
            rows.append((first, n % ring))
            n += 1
            for _ in range(self.start_step, self.end_step):
                while sum(len(r) for r, _ in rows) < b:
                    ensure(n)
                    if n not in windows:
                        raise RuntimeError(f"stream: no free buffer for chunk {n} (ring of {ring})")  # a bug
                    chunk = windows.pop(n)
                    for f in jobs.pop(n):
                        f.result()
                    rows.append((chunk, n % ring))
                    n += 1
                    ensure(n)  # decode ahead while this chunk is read
                take, from_slot, need = [], [], b
                while need:
                    run, slot = rows[0]
                    part, rest = run[:need], run[need:]
                    take.append(part)
                    from_slot.append(np.full(len(part), slot, np.int64))
                    held[slot] -= len(part)
                    need -= len(part)
                    if len(rest):
                        rows[0] = (rest, slot)
                    else:
                        rows.popleft()
                picked, slot_of = np.concatenate(take), np.concatenate(from_slot)

                def locate(q, slot_of=slot_of):
                    return maps[slot_of.reshape(-1, *[1] * (q.ndim - 1)), q]

                yield ds.batch_at(picked, {k: (slabs[k], locate) for k in keys})
                ensure(n)
        finally:
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
            for d in opened:
                d.close()
