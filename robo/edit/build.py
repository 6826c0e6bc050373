"""Write one output dataset from chosen episodes of one or more input datasets.

Episodes are renumbered in the order given; tasks are the ones the kept episodes use. A data or
video file whose every episode is kept unchanged is hardlinked; a data file is otherwise rewritten
(rows filtered, indices renumbered: parquet is small), a video file is cut at key frames (remuxed,
not re-encoded; re-encoded only if a kept episode does not start on a key frame). Dataset stats
are aggregated from the per-episode stats, those of the renumbered columns recomputed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robo import faults
from robo.dataset import layout
from robo.dataset import meta as mt
from robo.dataset import statistics as st
from robo.dataset.reader import DatasetMeta

RENUMBERED = ("index", "episode_index", "task_index")  # columns whose values an edit changes
Pick = tuple[int, dict]  # (input, its episode row)


@dataclass
class Plan:
    sources: list[DatasetMeta]
    picks: list[Pick]
    remove: list[str] = field(default_factory=list)
    rename: dict[str, str] = field(default_factory=dict)


def out_key(plan: Plan, key: str) -> str:
    return plan.rename.get(key, key)


def features(plan: Plan) -> dict:
    feats = plan.sources[0].features
    return {out_key(plan, k): v for k, v in feats.items() if k not in plan.remove}


def _rename_row(plan: Plan, row: dict) -> dict:
    """An episode row with removed features' columns dropped and renamed ones renamed."""
    if not plan.remove and not plan.rename:
        return {col: v for col, v in row.items() if not col.startswith("meta/episodes/")}
    out = {}
    for col, v in row.items():
        if col.startswith("meta/episodes/"):
            continue  # write_episodes places the rows in files anew
        prefix = next((p for p in ("stats/", "videos/") if col.startswith(p)), None)
        if prefix:
            key, _, rest = col[len(prefix):].rpartition("/")
            if key in plan.remove:
                continue
            col = f"{prefix}{out_key(plan, key)}/{rest}"
        out[col] = v
    return out


def build(plan: Plan, dst: Path) -> dict:
    """Write the dataset into the empty folder `dst`; counts of what was linked, rewritten, cut."""
    tasks = _tasks(plan)
    task_of = {t: i for i, t in enumerate(tasks)}
    rows = [_rename_row(plan, dict(r)) for _, r in plan.picks]
    start = 0
    for k, (row, (_, src)) in enumerate(zip(rows, plan.picks, strict=True)):
        row["episode_index"] = k
        row["dataset_from_index"], row["dataset_to_index"] = start, start + int(src["length"])
        start += int(src["length"])
    counts = {"data_linked": 0, "data_rewritten": 0, "videos_linked": 0, "videos_remuxed": 0, "videos_reencoded": 0}
    _check_order(plan)
    _write_data(plan, rows, task_of, dst, counts)
    faults.crash("edit.data")
    for key in plan.sources[0].video_keys:
        if key not in plan.remove:
            _write_videos(plan, rows, key, dst, counts)
    faults.crash("edit.videos")
    mt.write_tasks(dst, tasks)
    rows = mt.write_episodes(dst, rows)
    stats = mt.aggregate_stats(rows)
    for key, value in plan.sources[0].stats.items():  # features no episode row has stats of
        if out_key(plan, key) not in stats and key not in plan.remove and len(plan.sources) == 1:
            stats[out_key(plan, key)] = value
    mt.write_stats(dst, stats)
    info = dict(plan.sources[0].info)
    info["features"] = features(plan)
    layout.write_json_atomic(dst / layout.INFO, mt.refresh_info(info, rows, len(tasks)))
    return counts


def _check_order(plan: Plan) -> None:
    """Episodes go out input by input, each input's in its order: LeRobot finds a frame by its
    position in the data files taken in order, so those must run in `index` order."""
    keys = [(s, int(row["episode_index"])) for s, row in plan.picks]
    if keys != sorted(keys) or len(set(keys)) != len(keys):
        raise ValueError("edit plan: episodes must go out in input order, each once")


def _tasks(plan: Plan) -> list[str]:
    """The tasks the kept episodes use, in the inputs' order (input, then its task_index)."""
    used: dict[str, tuple[int, int]] = {}
    for s, row in plan.picks:
        order = {t: i for i, t in enumerate(plan.sources[s].tasks)}
        for t in row.get("tasks") or []:
            used.setdefault(t, (s, order.get(t, len(order))))
    return sorted(used, key=used.__getitem__)


def _groups(plan: Plan, prefix: str) -> dict[tuple[int, int, int], list[int]]:
    """(input, chunk, file) -> output positions of the kept episodes stored there, in order."""
    out: dict[tuple[int, int, int], list[int]] = {}
    for k, (s, row) in enumerate(plan.picks):
        out.setdefault((s, int(row[f"{prefix}/chunk_index"]), int(row[f"{prefix}/file_index"])), []).append(k)
    return out


def _all_in_file(src: DatasetMeta, prefix: str, chunk: int, file: int) -> list[int]:
    return [int(e["episode_index"]) for e in src.episodes
            if int(e[f"{prefix}/chunk_index"]) == chunk and int(e[f"{prefix}/file_index"]) == file]


def _write_data(plan: Plan, rows: list[dict], task_of: dict[str, int], dst: Path, counts: dict) -> None:
    loc = (0, 0)
    for n, ((s, chunk, file), members) in enumerate(_groups(plan, "data").items()):
        if n:
            loc = layout.next_file(*loc)
        src = plan.sources[s]
        rel_in = layout.data_path(chunk, file)
        picked = [plan.picks[k][1] for k in members]
        table = pq.read_table(src.root / rel_in)
        ep_col = table.column("episode_index").to_numpy()
        keep = np.isin(ep_col, [int(r["episode_index"]) for r in picked])
        new_ep = np.full(len(ep_col), -1, np.int64)
        for k, r in zip(members, picked, strict=True):
            new_ep[ep_col == int(r["episode_index"])] = k
        table = table.filter(pa.array(keep))
        new_ep = new_ep[keep]
        task_map = np.array([task_of.get(t, -1) for t in src.tasks], np.int64)
        new_index = np.concatenate([np.arange(rows[k]["dataset_from_index"], rows[k]["dataset_to_index"])
                                    for k in members]).astype(np.int64)
        old_task = table.column("task_index").to_numpy()
        new_task = task_map[old_task] if len(task_map) else old_task
        columns = set(table.column_names)
        same = (not (columns & {*plan.remove, *plan.rename}) and keep.all()
                and np.array_equal(new_ep, table.column("episode_index").to_numpy())
                and np.array_equal(new_index, table.column("index").to_numpy()) and np.array_equal(new_task, old_task))
        rel_out = layout.data_path(*loc)
        for k in members:
            rows[k]["data/chunk_index"], rows[k]["data/file_index"] = loc
        if same:
            layout.link_or_copy(src.root / rel_in, dst / rel_out)
            counts["data_linked"] += 1
            continue
        cols = {"index": new_index, "episode_index": new_ep, "task_index": new_task}
        for name, values in cols.items():
            table = table.set_column(table.schema.get_field_index(name), name, pa.array(values, pa.int64()))
        table = table.drop_columns([c for c in plan.remove if c in table.column_names])
        table = table.rename_columns([out_key(plan, c) for c in table.column_names])
        layout.write_parquet_atomic(dst / rel_out, table)
        counts["data_rewritten"] += 1
        remapped = not np.array_equal(task_map, np.arange(len(task_map)))
        for k, old in zip(members, picked, strict=True):  # the renumbered columns' per-episode stats
            _shift(rows[k], "index", rows[k]["dataset_from_index"] - int(old["dataset_from_index"]))
            _shift(rows[k], "episode_index", k - int(old["episode_index"]))
            if remapped and "stats/task_index/mean" in rows[k]:
                lo, hi = rows[k]["dataset_from_index"], rows[k]["dataset_to_index"]
                sel = slice(int(np.searchsorted(new_index, lo)), int(np.searchsorted(new_index, hi)))
                rows[k].update(st.flatten_episode_stats({"task_index": st.array_stats(new_task[sel])}))


def _shift(row: dict, name: str, by: int) -> None:
    """Stats of a column whose every value moved by `by` (indices renumbered): all but std and count
    move with it, so they stay exactly the writer's."""
    if not by:
        return
    for stat in ("min", "max", "mean", *st.QUANTILES):
        col = f"stats/{name}/{stat}"
        if row.get(col) is not None:
            row[col] = (np.asarray(row[col], np.float64) + by).tolist()


def _write_videos(plan: Plan, rows: list[dict], key: str, dst: Path, counts: dict) -> None:
    from robo.edit.video import cut

    new = out_key(plan, key)
    loc = (0, 0)
    for n, ((s, chunk, file), members) in enumerate(_groups(plan, f"videos/{key}").items()):
        if n:
            loc = layout.next_file(*loc)
        src = plan.sources[s]
        rel_in, rel_out = layout.video_path(key, chunk, file), layout.video_path(new, *loc)
        picked = [plan.picks[k][1] for k in members]
        for k in members:
            rows[k][f"videos/{new}/chunk_index"], rows[k][f"videos/{new}/file_index"] = loc
        if [int(r["episode_index"]) for r in picked] == _all_in_file(src, f"videos/{key}", chunk, file):
            layout.link_or_copy(src.root / rel_in, dst / rel_out)  # timestamps stay as they are
            counts["videos_linked"] += 1
            continue
        fps = src.fps
        segments = []
        placed = 0
        for k, r in zip(members, picked, strict=True):
            first = round(float(r[f"videos/{key}/from_timestamp"]) * fps)
            end = round(float(r[f"videos/{key}/to_timestamp"]) * fps)
            segments.append((first, end))
            rows[k][f"videos/{new}/from_timestamp"] = placed / fps
            rows[k][f"videos/{new}/to_timestamp"] = (placed + end - first) / fps
            placed += end - first
        how = cut(src.root / rel_in, segments, dst / rel_out, fps, _codec(src))
        counts["videos_remuxed" if how == "remux" else "videos_reencoded"] += 1


def _codec(src: DatasetMeta) -> dict | None:
    robo = src.info.get("robo") or {}
    if {"video_codec", "crf", "gop"} <= set(robo):
        return {"codec": robo["video_codec"], "crf": robo["crf"], "gop": robo["gop"]}
    return None
