"""Set the natural-language task of each episode and write a new dataset version.

Sources: `recorded` (keep the record-time tasks), `file` (YAML or CSV: episode -> task) and
`template` (format strings over the episode's metadata, e.g. "go {side} around the obstacle": each
episode gets one of them).
Tasks, the episodes' `tasks`, the data's `task_index` and its stats change consistently.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robo.dataset import layout
from robo.dataset import meta as mt
from robo.dataset import statistics as st
from robo.dataset.config import AnnotateConfig
from robo.dataset.instructions import missing_fields, pick, render
from robo.dataset.reader import DatasetMeta
from robo.dataset.versions import write_version
from robo.errors import RoboError

SOURCES = ("recorded", "file", "template")
REPORT = "meta/annotation_report.json"


def read_annotation_file(path) -> dict[int, str]:
    """{episode: task} from YAML ({0: "task", ...} or a list of {episode, task}) or CSV
    (header `episode,task`)."""
    p = Path(path)
    if not p.exists():
        raise RoboError(f"annotate.file {p}: not found")
    out: dict[int, str] = {}
    if p.suffix.lower() == ".csv":
        with open(p, newline="") as f:
            reader = csv.DictReader(f)
            if not reader.fieldnames or not {"episode", "task"} <= set(reader.fieldnames):
                raise RoboError(f"{p}: the CSV needs a header row with columns episode,task")
            for line, row in enumerate(reader, start=2):
                out[_episode(row["episode"], p, line)] = _task(row["task"], p, line)
        return out
    if p.suffix.lower() not in (".yaml", ".yml"):
        raise RoboError(f"annotate.file {p}: use a .yaml, .yml or .csv file")
    import yaml

    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise RoboError(f"{p}: invalid YAML ({str(e).splitlines()[0]})") from None
    if isinstance(doc, dict) and "episodes" in doc and not isinstance(doc["episodes"], str):
        doc = doc["episodes"]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out[_episode(k, p, k)] = _task(v, p, k)
    elif isinstance(doc, list):
        for i, item in enumerate(doc):
            if not isinstance(item, dict) or "episode" not in item or "task" not in item:
                raise RoboError(f"{p}: item {i} must be a mapping with 'episode' and 'task'")
            out[_episode(item["episode"], p, i)] = _task(item["task"], p, i)
    else:
        raise RoboError(f"{p}: expected a mapping episode -> task or a list of {{episode, task}}")
    return out


def _episode(v, path, where) -> int:
    try:
        return int(v)
    except (TypeError, ValueError):
        raise RoboError(f"{path} ({where}): episode {v!r} is not an integer") from None


def _task(v, path, where) -> str:
    if not isinstance(v, str) or not v.strip():
        raise RoboError(f"{path} ({where}): task {v!r} must be a non-empty string")
    return v.strip()


def render_template(template: str, metadata: dict, ep: int, recorded: str) -> str:
    fields = {"episode_index": ep, "task": recorded, **metadata}
    try:
        missing = missing_fields(template, fields)
    except ValueError as exc:
        raise RoboError(f"annotate.templates: {exc}") from None
    if missing:
        raise RoboError(f"annotate.templates: episode {ep} has no metadata key {missing[0]!r} "
                        f"(it has {sorted(fields)}); fix the template or re-record")
    return render(template, fields)


def plan(meta: DatasetMeta, source: str, file=None, templates: list[str] | None = None) -> dict[int, str | None]:
    """New task per episode (None = keep the recorded per-frame tasks)."""
    if source not in SOURCES:
        raise RoboError(f"annotate.source {source!r}: use one of {', '.join(SOURCES)}")
    n = meta.total_episodes
    if source == "recorded":
        return {ep: None for ep in range(n)}
    if source == "file":
        if not file:
            raise RoboError("annotate.source=file needs annotate.file (a YAML or CSV path)")
        table = read_annotation_file(file)
        bad = sorted(e for e in table if not 0 <= e < n)
        if bad:
            raise RoboError(f"{file}: episodes {bad[:5]} do not exist (the dataset has {n})")
        return {ep: table.get(ep) for ep in range(n)}
    if not templates:
        raise RoboError("annotate.source=template needs annotate.templates, e.g. ['go {side} around the obstacle']")
    return {ep: render_template(pick(templates, ep), meta.episode_metadata(ep), ep,
                                ", ".join(meta.episodes[ep]["tasks"])) for ep in range(n)}


def annotate(src: str | Path, dst: str | Path, options: AnnotateConfig) -> dict:
    """Write the annotated version at `dst` (with REPORT, what changed); returns its summary."""
    source, file, template = options.source, options.file, options.templates
    meta = DatasetMeta(src)
    if meta.total_episodes == 0:
        raise RoboError(f"{meta.root}: the dataset has no episodes to annotate")
    new = plan(meta, source, file, template)
    # New task table: tasks in order of first use over the episodes.
    tasks: list[str] = []
    for ep, e in enumerate(meta.episodes):
        for t in ([new[ep]] if new[ep] is not None else e["tasks"]):
            if t not in tasks:
                tasks.append(t)
    tid = {t: i for i, t in enumerate(tasks)}
    old_to_new = np.asarray([tid.get(t, -1) for t in meta.tasks] or [-1], np.int64)
    changes = []
    episodes = []
    ep_task_index: dict[int, np.ndarray] = {}

    def rewrite(rel: str) -> pa.Table:
        table = pq.read_table(meta.root / rel)
        ti = table.column("task_index").to_numpy().astype(np.int64)
        eps = table.column("episode_index").to_numpy()
        out = old_to_new[np.clip(ti, 0, len(old_to_new) - 1)]
        for ep in np.unique(eps):
            rows = eps == ep
            if new.get(int(ep)) is not None:
                out[rows] = tid[new[int(ep)]]
            ep_task_index[int(ep)] = out[rows]
        col = table.schema.get_field_index("task_index")
        return table.set_column(col, "task_index", pa.array(out, pa.int64()))

    # Rewrite the data first (it fills ep_task_index), then the episode rows.
    data_tables = {rel: rewrite(rel) for rel in sorted(
        {layout.data_path(e["data/chunk_index"], e["data/file_index"]) for e in meta.episodes})}
    for ep, e in enumerate(meta.episodes):
        row = dict(e)
        row["tasks"] = [new[ep]] if new[ep] is not None else list(e["tasks"])
        for name, v in st.array_stats(ep_task_index[ep]).items():
            row[f"stats/task_index/{name}"] = np.asarray(v).tolist()
        if row["tasks"] != list(e["tasks"]):
            changes.append({"episode": ep, "before": list(e["tasks"]), "after": row["tasks"]})
        episodes.append(row)
    stats = dict(meta.stats)
    agg = mt.aggregate_stats(episodes)
    if "task_index" in agg:
        stats["task_index"] = agg["task_index"]
    summary = {"source": source, "episodes": meta.total_episodes, "episodes_changed": len(changes),
            "tasks_before": len(meta.tasks), "tasks_after": len(tasks), "changes": changes, "tasks": tasks}
    # what changed goes with the new version (LeRobot ignores extra files in meta/)
    counts = write_version(meta, dst, episodes, tasks, meta.info, stats, rewrite_data=data_tables.get,
                           extras={REPORT: {k: summary[k] for k in sorted(summary)}})
    summary.update(files_linked=counts["linked"], files_copied=counts["copied"], files_rewritten=counts["rewritten"])
    return summary


def print_changes(summary: dict, limit: int = 20) -> None:
    """A table of the first episodes whose task changed."""
    from rich.table import Table

    from robo.console import console

    if not summary["changes"]:
        return
    table = Table(title=f"annotate ({summary['source']}): {summary['episodes_changed']} of "
                  f"{summary['episodes']} episodes changed")
    for col in ("episode", "before", "after"):
        table.add_column(col)
    for c in summary["changes"][:limit]:
        table.add_row(str(c["episode"]), "; ".join(c["before"]), "; ".join(c["after"]))
    console.print(table)
