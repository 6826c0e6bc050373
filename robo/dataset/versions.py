"""Write a new version of a dataset folder: new metadata, rewritten or hardlinked data, hardlinked
videos (no video bytes duplicated). The new version is built beside `dst` and moved into place."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow as pa

from robo import atomic
from robo.dataset import layout
from robo.dataset import meta as mt
from robo.dataset.reader import DatasetMeta
from robo.errors import RoboError


def write_version(src: DatasetMeta, dst, episodes: list[dict], tasks: list[str], info: dict,
                  stats: dict, rewrite_data: Callable[[str], pa.Table | None] | None = None,
                  extras: dict[str, Any] | None = None) -> dict:
    """Build `dst` from `src` under its writer lock and swap it in whole; `rewrite_data(rel_path)`
    returns a new table or None (= hardlink); `extras` are JSON files (relative path -> content)
    that go with the version. Returns counts of linked / copied / rewritten files."""
    from robo.lock import writer_lock

    dst = Path(dst)
    if dst.resolve() == src.root.resolve():
        raise RoboError(f"{dst}: the output dataset must differ from the input {src.root}")
    with writer_lock(dst, "dataset"):
        return _write(src, dst, episodes, tasks, info, stats, rewrite_data, extras or {})


def _write(src: DatasetMeta, dst: Path, episodes: list[dict], tasks: list[str], info: dict, stats: dict,
           rewrite_data: Callable[[str], pa.Table | None] | None, extras: dict[str, Any]) -> dict:
    tmp = dst.with_name(f".{dst.name}.tmp-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    counts = {"linked": 0, "copied": 0, "rewritten": 0}
    try:
        data_files = sorted({layout.data_path(e["data/chunk_index"], e["data/file_index"]) for e in episodes})
        for rel in data_files:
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
