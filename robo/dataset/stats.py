"""`robo stats`: recompute meta/stats.json and the per-episode stats, streaming.

Memory stays bounded: data files are read one at a time (each is at most
data_files_size_in_mb), dataset-wide quantiles come from fixed-bin histograms (two passes),
and images are sampled (`image_samples_per_episode` frames per episode, per channel on
pixels / 255, exact 256-bin histograms). Data, videos and tasks are hardlinked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from robo.dataset import layout
from robo.dataset import statistics as st
from robo.dataset.reader import DatasetMeta
from robo.dataset.versions import write_version
from robo.errors import RoboError


def _iter_files(meta: DatasetMeta, keys: list[str]):
    """(episode rows of the file, {key: (N, ...) array}, episode_index array) per data file."""
    by_file: dict[str, list[dict]] = {}
    for e in meta.episodes:
        by_file.setdefault(layout.data_path(e["data/chunk_index"], e["data/file_index"]), []).append(e)
    for rel, eps in by_file.items():
        try:
            table = pq.read_table(meta.root / rel, columns=list(dict.fromkeys([*keys, "episode_index"])))
        except Exception as e:  # noqa: BLE001 - arrow raises many types for corrupt files
            raise RoboError(f"{meta.root / rel}: unreadable parquet ({e}); run robo validate") from None
        cols = {k: layout.column_numpy(table.column(k), meta.features[k]) for k in keys}
        yield eps, cols, table.column("episode_index").to_numpy()
        del table, cols


def sample_positions(length: int, k: int) -> np.ndarray:
    """k frame indices spread evenly over an episode (all frames if it is shorter)."""
    if k <= 0 or length <= k:
        return np.arange(length)
    return np.unique(np.round(np.linspace(0, length - 1, k)).astype(np.int64))


def compute(meta: DatasetMeta, image_samples_per_episode: int = 20, bins: int = 4096
            ) -> tuple[dict, dict[int, dict]]:
    """(dataset stats, {episode: stats}) for every numeric and video feature."""
    keys = layout.numeric_keys(meta.features)
    per_ep: dict[int, dict] = {e["episode_index"]: {} for e in meta.episodes}
    streams = {k: st.StreamingStats(bins) for k in keys}
    for eps, cols, ep_col in _iter_files(meta, keys):  # pass 1: moments, per-episode exact stats
        for e in eps:
            rows = ep_col == e["episode_index"]
            for k in keys:
                x = cols[k][rows]
                per_ep[e["episode_index"]][k] = st.array_stats(x)
                streams[k].update(x)
    for _, cols, _ in _iter_files(meta, keys):  # pass 2: histograms for the quantiles
        for k in keys:
            streams[k].update_hist(cols[k])
    shape_of = {k: tuple(meta.features[k]["shape"]) for k in keys}
    stats = {k: streams[k].result(shape_of[k]) for k in keys if streams[k].n}
    if meta.video_keys:
        from robo.dataset.video import FrameReader

        for key in meta.video_keys:
            total = None
            frames = 0
            for ep, e in enumerate(meta.episodes):
                reader = FrameReader(meta.video_file(ep, key), meta.fps)
                try:
                    pos = sample_positions(int(e["length"]), image_samples_per_episode)
                    t0 = e[f"videos/{key}/from_timestamp"]
                    hist = None
                    for p in pos:
                        img = reader.frame_at(t0 + p / meta.fps)
                        h = st.channel_histogram(img)
                        hist = h if hist is None else hist + h
                finally:
                    reader.close()
                per_ep[ep][key] = st.image_stats(hist, len(pos))
                total = hist if total is None else total + hist
                frames += len(pos)
            stats[key] = st.image_stats(total, frames)
    return stats, per_ep


def stats(src: str | Path, dst: str | Path, image_samples_per_episode: int, bins: int, compact: bool = False) -> dict:
    """Write `dst`: `src` with meta/stats.json and the episodes' stats/* columns recomputed, its
    small recording files merged into files of LeRobot's sizes when `compact`."""
    meta = DatasetMeta(src)
    if meta.total_episodes == 0:
        raise RoboError(f"{meta.root}: the dataset has no episodes")
    table, per_ep = compute(meta, image_samples_per_episode, bins)
    episodes = []
    for e in meta.episodes:
        row = {k: v for k, v in e.items() if not k.startswith("stats/")}
        row.update(st.flatten_episode_stats(per_ep[e["episode_index"]]))
        episodes.append(row)
    counts = write_version(meta, dst, episodes, meta.tasks, meta.info, table, compact=compact)
    return {"episodes": meta.total_episodes, "frames": meta.total_frames, "features": len(table),
            "image_frames_per_camera": max([int(np.asarray(table[k]["count"])[0]) for k in meta.video_keys]
                                           or [0]),
            "files_linked": counts["linked"], "files_copied": counts["copied"], "files_merged": counts["merged"]}


def summary_rows(stats: dict) -> list[tuple]:
    """(feature, dims, min, max, mean, std) rows for a terminal table."""
    rows = []
    for k, s in stats.items():
        rows.append((k, int(np.asarray(s["mean"]).size), float(np.min(s["min"])), float(np.max(s["max"])),
                     float(np.mean(s["mean"])), float(np.mean(s["std"]))))
    return rows
