"""Lineage: which dataset and which checkpoint an artefact came from, across machines.

Each stage's MLflow run carries the DVC hash of every path it reads (`robo.in.<key>`) and
writes (`robo.out.<key>`), computed with DVC's own hashing, so the values are the ones
`dvc.lock` records. `robo lineage <path>` walks the committed `dvc.lock` from the stage that
wrote the path back through the outputs its dependencies are, and finds each step's run by
those hashes: dataset -> checkpoint -> evaluation, wherever the runs were logged.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from robo.errors import RoboError


def content_hashes(path: str | Path) -> dict[str, str]:
    """DVC's md5 of a file, or of a folder (`<md5>.dir`) and of each entry directly inside it,
    as dvc.lock records them: {"": the path's own, "<entry>": ...}; empty if the path is absent.

    Entries count because dvc.yaml may track the files of an output folder one by one (eval's
    metrics.json, rollouts/, ...); one pass over the files gives all of them.
    """
    from dvc.fs import LocalFileSystem
    from dvc_data.hashfile.build import build
    from dvc_data.hashfile.db import HashFileDB
    from dvc_data.hashfile.tree import Tree

    path = os.path.abspath(path)
    if not os.path.exists(path):
        return {}
    fs = LocalFileSystem()
    with tempfile.TemporaryDirectory() as tmp:  # dry run: the staging area stays empty
        odb = HashFileDB(fs, tmp)
        _, _, obj = build(odb, path, fs, "md5", dry_run=True)
        found = {"": str(obj.hash_info.value)}
        if isinstance(obj, Tree):
            for name in sorted({key[0] for key, _, _ in obj}):
                child = obj.get_obj(odb, (name,))
                found[name] = str(child.hash_info.value if isinstance(child, Tree) else child.oid)
    return found


def content_hash(path: str | Path) -> str | None:
    """DVC's md5 of a file or folder, as dvc.lock records it; None if absent."""
    return content_hashes(path).get("")


@dataclass
class Step:
    stage: str  # the DVC stage name, e.g. train@diffusion
    outs: dict[str, str]  # project-relative path -> hash, as dvc.lock records them
    deps: dict[str, str]
    parents: list[str] = field(default_factory=list)  # stages whose outputs it reads
    run: dict[str, Any] | None = None  # the matching MLflow run, if the store has it


def lock_file(root: Path, target: Path) -> tuple[Path, Path]:
    """The dvc.lock that records `target` (a project-relative path) and the folder of its project."""
    parts = target.parts
    if len(parts) > 2 and parts[0] == "pipelines" and (root / "pipelines" / parts[1] / ".dvc").is_dir():
        folder = root / "pipelines" / parts[1]  # a per-task pipeline: its own DVC project
    else:
        folder = root
    return folder / "dvc.lock", folder


def read_lock(root: Path, lock: Path) -> dict[str, Step]:
    if not lock.is_file():
        raise RoboError(f"{lock.relative_to(root)} not found: run `dvc repro` (or check out a commit that has it)")
    data = yaml.safe_load(lock.read_text()) or {}
    folder = lock.parent

    def entries(items: list[dict]) -> dict[str, str]:
        found = {}
        for item in items or []:
            rel = os.path.relpath(os.path.normpath(folder / item["path"]), root)
            found[rel] = str(item.get("md5") or item.get("hash") or "")
        return found

    return {name: Step(name, entries(spec.get("outs")), entries(spec.get("deps")))
            for name, spec in (data.get("stages") or {}).items()}


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip("/") + "/")


def trace(root: Path, target: str | Path, runs: list[dict[str, Any]] | None = None) -> list[Step]:
    """The steps that produced `target`, newest first, each with its run from `runs` (MLflow runs
    as dicts with `tags`, `run_id`, `start_time`) when one matches its stage and output hashes."""
    root = root.resolve()
    rel = Path(os.path.relpath(Path(target).resolve(), root))
    if rel.parts and rel.parts[0] == "..":
        raise RoboError(f"{target}: not inside the project {root}")
    lock, _ = lock_file(root, rel)
    steps = read_lock(root, lock)
    wanted = str(rel)
    first = [s for s in steps.values() if any(_inside(o, wanted) or _inside(wanted, o) for o in s.outs)]
    if not first:
        raise RoboError(f"{rel}: no stage in {lock.relative_to(root)} writes it (its outputs are listed there)")
    if len(first) > 1:
        names = ", ".join(s.stage for s in first)
        raise RoboError(f"{rel}: written by several stages ({names}): name one of their outputs")
    outs = [(o, s.stage) for s in steps.values() for o in s.outs]
    order, todo = [], [first[0].stage]
    while todo:
        name = todo.pop(0)
        if name in order:
            continue
        order.append(name)
        step = steps[name]
        # a dependency is another stage's output, or a folder holding some (report reads reports/eval)
        step.parents = sorted({stage for d in step.deps for o, stage in outs
                               if stage != name and (_inside(o, d) or _inside(d, o))})
        todo += step.parents
    chain = [steps[name] for name in order]
    for step in chain:
        step.run = _matching_run(step, runs or [])
    return chain


def _matching_run(step: Step, runs: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The newest run of this stage's verb whose recorded output hashes include one of the lock's
    (run by DVC or by hand: the hashes say which run wrote what the lock records)."""
    hashes = set(step.outs.values())
    verb = step.stage.split("@")[0]
    found = [r for r in runs if r["tags"].get("robo.stage") == verb
             and hashes & {v for k, v in r["tags"].items() if k.startswith("robo.out.") and not k.endswith(".path")}]
    return max(found, key=lambda r: r["start_time"]) if found else None


def mlflow_runs(uri: str, experiment: str) -> list[dict[str, Any]]:
    """Every run of the experiment that recorded output hashes, as plain dicts."""
    from mlflow.tracking import MlflowClient

    if uri.startswith("sqlite:///") and not Path(uri[len("sqlite:///"):]).is_file():
        return []  # no local store yet: nothing was tracked here (opening it would create one)
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return []
    runs = client.search_runs([exp.experiment_id], max_results=50000)
    return [{"run_id": r.info.run_id, "start_time": r.info.start_time, "status": r.info.status,
             "tags": dict(r.data.tags)} for r in runs if any(k.startswith("robo.out.") for k in r.data.tags)]


def show(chain: list[Step], uri: str) -> None:
    """The chain as a tree: each step's outputs and hashes, and the run that wrote them."""
    import sys

    from rich.console import Console
    from rich.markup import escape
    from rich.tree import Tree as RichTree

    console = Console(file=sys.stdout, highlight=False)  # the command's result, not a status line
    steps = {s.stage: s for s in chain}
    top = RichTree(f"[bold]{escape(chain[0].stage)}[/] and what it read (runs from {escape(uri)})")

    def add(node, step: Step, seen: set[str]) -> None:
        run = step.run
        when = ""
        if run:
            import datetime

            start = datetime.datetime.fromtimestamp(run["start_time"] / 1000).strftime("%Y-%m-%d %H:%M")
            commit = run["tags"].get("robo.git_commit", "?")[:12]
            when = f"run {run['run_id'][:12]} {start} commit {commit}"
        else:
            when = "[yellow]no MLflow run with these outputs in this store[/]"
        outs = escape(", ".join(f"{p} {h[:12]}" for p, h in sorted(step.outs.items())))
        branch = node.add(f"[bold]{escape(step.stage)}[/]  {when}\n[dim]{outs}[/]")
        for parent in step.parents:
            if parent in seen:
                branch.add(f"[dim]{escape(parent)} (above)[/]")
                continue
            seen.add(parent)
            add(branch, steps[parent], seen)

    add(top, chain[0], {chain[0].stage})
    console.print(top)
