"""Reading and writing the metadata files: tasks.parquet, episodes parquet, stats.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robo.dataset import layout
from robo.dataset import statistics as st
from robo.errors import RoboError

# pandas metadata so `pd.read_parquet(tasks.parquet)` (LeRobot) gets the `task` index back.
_TASKS_PANDAS = {
    "index_columns": ["task"], "column_indexes": [],
    "columns": [
        {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
         "numpy_type": "int64", "metadata": None},
        {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
         "metadata": None},
    ],
    "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0",
}


def write_tasks(root: Path, tasks: list[str]) -> None:
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()),
                      "task": pa.array(tasks, pa.string())})
    table = table.replace_schema_metadata({b"pandas": json.dumps(_TASKS_PANDAS).encode()})
    layout.write_parquet_atomic(root / layout.TASKS, table)


def read_tasks(root: Path) -> list[str]:
    """Task strings ordered by task_index (v3.0 parquet with a `task` index/column)."""
    path = root / layout.TASKS
    if not path.exists():
        return []
    try:
        t = pq.read_table(path).to_pydict()
    except Exception as e:  # noqa: BLE001 - any arrow error means a corrupt file
        raise RoboError(f"{path}: unreadable parquet ({e})") from None
    if "task" not in t:
        names = [k for k in t if k != "task_index"]
        if len(names) != 1:
            raise RoboError(f"{path}: no `task` column or index")
        t["task"] = t[names[0]]
    by_index = dict(zip(t["task_index"], t["task"], strict=True))
    tasks = [by_index.get(i) for i in range(len(by_index))]
    if None in tasks:
        raise RoboError(f"{path}: task_index values are not 0..{len(by_index) - 1}")
    return tasks


def episode_files(root: Path) -> list[Path]:
    return sorted((root / layout.EPISODES_DIR).glob("*/*.parquet"))


def read_episodes(root: Path) -> list[dict]:
    """All episode rows, sorted by episode_index, stats columns included."""
    rows: list[dict] = []
    for path in episode_files(root):
        try:
            rows.extend(pq.read_table(path).to_pylist())
        except Exception as e:  # noqa: BLE001 - any arrow error means a corrupt file
            raise RoboError(f"{path}: unreadable parquet ({e})") from None
    rows.sort(key=lambda r: r["episode_index"])
    return rows


def write_episodes(root: Path, rows: list[dict], changed_from: int = 0) -> list[dict]:
    """Write the episode rows into their meta/episodes files; returns the rows with their file set.

    A row keeps the file it came from (`meta/episodes/chunk_index`/`file_index`, as LeRobot
    spreads long datasets over several); a new row goes to the last file, or to the next one once
    the last holds EPISODES_PER_FILE rows. Only files holding rows from episode `changed_from`
    on are rewritten, so appending an episode rewrites one small file, whatever the dataset's size.
    """
    out: list[dict] = []
    last = (0, 0)
    count: dict[tuple[int, int], int] = {}
    for r in rows:
        loc = _episodes_file(r)
        if loc is None:  # only a new row is copied: appending stays cheap for long datasets
            loc = last if count.get(last, 0) < layout.EPISODES_PER_FILE else layout.next_file(*last)
            r = {**r, "meta/episodes/chunk_index": loc[0], "meta/episodes/file_index": loc[1]}
        count[loc] = count.get(loc, 0) + 1
        last = max(last, loc)
        out.append(r)
    groups: dict[tuple[int, int], list[dict]] = {}
    for r in out:
        if r["episode_index"] >= changed_from:
            groups.setdefault(_episodes_file(r), [])
    for r in out:
        loc = _episodes_file(r)
        if loc in groups:
            groups[loc].append(r)
    for loc, group in sorted(groups.items()):
        cols: dict[str, list] = {}
        for r in group:
            for k in r:
                cols.setdefault(k, [])
        table = pa.table({k: [r.get(k) for r in group] for k in cols})
        layout.write_parquet_atomic(root / layout.episodes_path(*loc), table)
    return out


def _episodes_file(row: dict) -> tuple[int, int] | None:
    chunk, file = row.get("meta/episodes/chunk_index"), row.get("meta/episodes/file_index")
    return None if chunk is None or file is None else (int(chunk), int(file))


def episode_stats(row: dict) -> dict[str, dict[str, np.ndarray]]:
    return st.unflatten_episode_stats(row)


def aggregate_stats(rows: list[dict]) -> dict[str, dict[str, np.ndarray]]:
    per = [episode_stats(r) for r in rows]
    keys: list[str] = []
    for p in per:
        keys.extend(k for k in p if k not in keys)
    return {k: st.aggregate([p[k] for p in per if k in p]) for k in keys}


def write_stats(root: Path, stats: dict) -> None:
    layout.write_json_atomic(root / layout.STATS, st.to_json(stats))


def read_stats(root: Path) -> dict[str, dict[str, np.ndarray]]:
    path = root / layout.STATS
    if not path.exists():
        return {}
    return st.from_json(layout.read_json(path))


def refresh_info(info: dict, rows: list[dict], n_tasks: int) -> dict:
    """info.json totals and split from the committed episodes."""
    info = dict(info)
    info["total_episodes"] = len(rows)
    info["total_frames"] = int(sum(r["length"] for r in rows))
    info["total_tasks"] = n_tasks
    info["splits"] = {"train": f"0:{len(rows)}"} if rows else {}
    return info
