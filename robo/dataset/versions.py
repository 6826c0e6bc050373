"""Write a new version of a dataset folder: new metadata, rewritten or hardlinked data, hardlinked
videos (no video bytes duplicated). The new version is built beside `dst` and moved into place."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from robo import atomic
from robo.dataset import layout
from robo.dataset import meta as mt
from robo.dataset.reader import DatasetMeta
from robo.errors import RoboError


def write_version(src: DatasetMeta, dst, episodes: list[dict], tasks: list[str], info: dict,
                  stats: dict, rewrite_data: Callable[[str], pa.Table | None] | None = None,
                  extras: dict[str, Any] | None = None, compact: bool = False) -> dict:
    """Build `dst` from `src` under its writer lock and swap it in whole; `rewrite_data(rel_path)`
    returns a new table or None (= hardlink); `extras` are JSON files (relative path -> content)
    that go with the version; `compact` merges small files into files of the dataset's sizes
    (robo.dataset.compact). Returns counts of linked / copied / rewritten / merged files."""
    from robo.lock import writer_lock

    dst = Path(dst)
    if dst.resolve() == src.root.resolve():
        raise RoboError(f"{dst}: the output dataset must differ from the input {src.root}")
    merges: dict[str, list[tuple[str, int]]] = {}
    if compact:
        from robo.dataset.compact import plan

        episodes, merges = plan(src, episodes)
    with writer_lock(dst, "dataset"):
        return _write(src, dst, episodes, tasks, info, stats, rewrite_data, extras or {}, merges)


def _write(src: DatasetMeta, dst: Path, episodes: list[dict], tasks: list[str], info: dict, stats: dict,
           rewrite_data: Callable[[str], pa.Table | None] | None, extras: dict[str, Any],
           merges: dict[str, list[tuple[str, int]]]) -> dict:
    atomic.clean_siblings(dst, "tmp")  # what killed writes of this version left
    tmp = atomic.sibling(dst, "tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    counts = {"linked": 0, "copied": 0, "rewritten": 0, "merged": 0}
    try:
        data_files = sorted({layout.data_path(e["data/chunk_index"], e["data/file_index"]) for e in episodes})
        for rel in data_files:
            if rel in merges:
                parts = [(rewrite_data(s) if rewrite_data else None, s, n) for s, n in merges[rel]]
                tables = [(t if t is not None else pq.read_table(src.root / s)).slice(0, n) for t, s, n in parts]
                layout.write_parquet_atomic(tmp / rel, pa.concat_tables(tables))
                counts["merged"] += len(tables)
                continue
            table = rewrite_data(rel) if rewrite_data else None
            if table is None:
                counts["linked" if layout.link_or_copy(src.root / rel, tmp / rel) == "link" else "copied"] += 1
            else:
                layout.write_parquet_atomic(tmp / rel, table)
                counts["rewritten"] += 1
        for key in src.video_keys:
            rels = sorted({layout.video_path(key, e[f"videos/{key}/chunk_index"], e[f"videos/{key}/file_index"])
                           for e in episodes})
            for rel in rels:
                if rel in merges:
                    from robo.dataset.video import concat_videos

                    (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
                    concat_videos([(src.root / s, n) for s, n in merges[rel]], tmp / rel, src.fps)
                    counts["merged"] += len(merges[rel])
                    continue
                how = layout.link_or_copy(src.root / rel, tmp / rel)
                counts["linked" if how == "link" else "copied"] += 1
        mt.write_tasks(tmp, tasks)
        mt.write_episodes(tmp, episodes)
        mt.write_stats(tmp, stats)
        layout.write_json_atomic(tmp / layout.INFO, mt.refresh_info(info, episodes, len(tasks)))
        for rel, content in extras.items():
            atomic.write_json(tmp / rel, content)
        atomic.replace_dir(tmp, dst)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return counts
