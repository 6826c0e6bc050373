"""Compaction: the small files of a recording merged into files of LeRobot's sizes.

While recording, files stay small (`record.max_file_mb`) so that each save copies little. A
later version (`robo stats`, `stats.compact`) merges consecutive files until a merged one reaches
the dataset's `data_files_size_in_mb` / `video_files_size_in_mb` (LeRobot's 100 / 200 MB):
parquet tables concatenated, MP4s remuxed (no re-encoding). Episodes keep their order; their
file indices and video timestamps are rewritten to match.
"""

from __future__ import annotations

from collections.abc import Callable

from robo.dataset import layout
from robo.dataset.reader import DatasetMeta

MB = 1024 * 1024
Loc = tuple[int, int]


def plan(meta: DatasetMeta, episodes: list[dict]) -> tuple[list[dict], dict[str, list[tuple[str, int]]]]:
    """(episode rows with their new files, {new file: [(source file, rows or frames to keep), ...]}).

    Files that keep their place are not in the second value (they are hardlinked). Kinds whose
    episodes are not in file order (a layout robo never writes) are left as they are.
    """
    rows = [dict(e) for e in episodes]
    merges: dict[str, list[tuple[str, int]]] = {}
    _merge(meta, rows, merges, "data", layout.data_path, meta.info["data_files_size_in_mb"], video=False)
    for key in meta.video_keys:
        _merge(meta, rows, merges, f"videos/{key}", lambda c, f, k=key: layout.video_path(k, c, f),
               meta.info["video_files_size_in_mb"], video=True)
    return rows, merges


def _merge(meta: DatasetMeta, rows: list[dict], merges: dict, prefix: str, path: Callable[[int, int], str],
           target_mb: float, video: bool) -> None:
    def loc(r: dict) -> Loc:
        return int(r[f"{prefix}/chunk_index"]), int(r[f"{prefix}/file_index"])

    order = list(dict.fromkeys(loc(r) for r in rows))
    if order != sorted(order) or len(order) < 2:
        return
    used: dict[Loc, int] = {}  # rows (data) or frames (video) of each source file its episodes use
    for r in rows:
        n = round(float(r[f"{prefix}/to_timestamp"]) * meta.fps) if video else int(r["length"])
        used[loc(r)] = max(used.get(loc(r), 0), n) if video else used.get(loc(r), 0) + n
    groups: list[tuple[Loc, list[Loc]]] = []
    size = 0
    for src in order:
        nbytes = (meta.root / path(*src)).stat().st_size
        if groups and size + nbytes <= target_mb * MB:
            groups[-1][1].append(src)
            size += nbytes
        else:
            groups.append((layout.next_file(*groups[-1][0]) if groups else (0, 0), [src]))
            size = nbytes
    target: dict[Loc, tuple[Loc, float]] = {}  # source -> (output file, seconds before it there)
    for out, sources in groups:
        if sources != [out]:
            merges[path(*out)] = [(path(*s), used[s]) for s in sources]
        t = 0.0
        for src in sources:
            target[src] = (out, t)
            t += used[src] / meta.fps
    for r in rows:
        (chunk, file), shift = target[loc(r)]
        r[f"{prefix}/chunk_index"], r[f"{prefix}/file_index"] = chunk, file
        if video:
            for end in ("from", "to"):
                r[f"{prefix}/{end}_timestamp"] = float(r[f"{prefix}/{end}_timestamp"]) + shift
