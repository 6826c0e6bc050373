"""Importers: outside datasets become LeRobot v3.0 datasets, written by robo's own writer.

One module per layout (`LAYOUTS`, found by name), each with `scan(source, options) -> Plan`
(every check that needs no decoding) whose episodes then yield their frames. `import_dataset`
detects the layout (`import.layout=auto`), builds the dataset in a hidden sibling of its
target and swaps it in whole: a failed import leaves nothing behind and an existing dataset
as it was. This module stays light (the config schema reads LAYOUTS).
"""

from __future__ import annotations

import importlib
import shutil
import time
from pathlib import Path

from robo.errors import RoboError
from robo.registry import suggest

LAYOUTS = ("lerobot_v21", "aloha_hdf5", "robomimic_hdf5")


def detect(source: Path) -> str:
    """The layout of `source`, from its files: a v2.1 meta/info.json, or the groups of an HDF5 file."""
    from robo.dataset.importers import common as c

    if not source.exists():
        raise RoboError(f"{source}: not found (import.source)")
    if source.is_dir():
        if (source / "meta" / "info.json").is_file():
            return "lerobot_v21"
        files = c.hdf5_files(source)
        if not files:
            raise RoboError(f"{source}: unknown layout: no meta/info.json (LeRobot v2.1) and no .hdf5 files; "
                            f"set import.layout to one of {', '.join(LAYOUTS)}")
        probe = files[0]
    elif source.suffix in c.HDF5_SUFFIXES:
        probe = source
    else:
        raise RoboError(f"{source}: unknown layout: neither a dataset folder nor an .hdf5 file")
    with c.open_h5(probe) as f:
        data = f.get("data")
        if data is not None and hasattr(data, "keys") and any(k.startswith("demo") for k in data):
            return "robomimic_hdf5"
        if "observations" in f and "action" in f:
            return "aloha_hdf5"
    raise RoboError(f"{probe}: unknown layout: neither data/demo_N (robomimic) nor /observations and /action (ALOHA); "
                    f"set import.layout to one of {', '.join(LAYOUTS)}")


def layout_of(source: Path, name: str) -> str:
    name = str(name)
    if name == "auto":
        return detect(source)
    if name not in LAYOUTS:
        raise RoboError(f"{source}: unknown layout {name!r}{suggest(name, ('auto', *LAYOUTS))}")
    return name


def scan(source: str | Path, options):
    """The checked Plan of `source` (see robo/dataset/importers/common.py)."""
    source = Path(source)
    if not source.exists():
        raise RoboError(f"{source}: not found (import.source)")
    name = layout_of(source, options.layout)
    return importlib.import_module(f"{__name__}.{name}").scan(source, options)


def import_dataset(options, dataset: str | Path) -> dict:
    """`robo import`: write the source `options.source` as a LeRobot v3.0 dataset at `dataset`.

    `options` is an ImportConfig (robo.dataset.config; `robo.config.preset("import", source=...)`)."""
    from robo.console import progress
    from robo.lock import writer_lock

    if options.source is None:
        raise RoboError("import.source is not set: robo import import.source=<file or folder>")
    source, out = Path(str(options.source)), Path(str(dataset))
    if source.exists() and out.exists() and source.resolve() == out.resolve():
        raise RoboError(f"{out}: import.source and the output dataset are the same folder; import into another")
    start = time.perf_counter()
    plan = scan(source, options)
    with writer_lock(out, "dataset"):
        if out.exists() and any(out.iterdir()):
            if not options.overwrite:
                raise RoboError(f"{out}: a dataset is already there; pass import.overwrite=true to replace it")
            if not (out / "meta" / "info.json").is_file():
                raise RoboError(f"import.overwrite=true: {out} is not a dataset (no meta/info.json); not replacing it")
        with progress() as bar:
            job = bar.add_task(f"import {plan.layout}", total=len(plan.episodes))
            frames = _write(plan, out, options, lambda: bar.advance(job))
    wall = time.perf_counter() - start
    return {"layout": plan.layout, "episodes": len(plan.episodes), "frames": frames, "fps": plan.fps,
            "cameras": sum(ft["dtype"] == "video" for ft in plan.features.values()),
            "frames_per_s": round(frames / wall, 1) if wall > 0 else 0.0}


def _write(plan, out: Path, options, advance) -> int:
    """Every episode into a hidden sibling of `out`, swapped in only once all are saved."""
    from robo import atomic
    from robo.dataset.writer import DatasetWriter
    from robo.lock import lock_path

    atomic.clean_siblings(out, "import")  # folders a killed import left: never swapped in
    tmp = atomic.sibling(out, "import")
    frames = 0
    try:
        with DatasetWriter.create(tmp, fps=plan.fps, features=plan.features, robot_type=plan.robot_type,
                                  video_codec=str(options.video_codec), max_file_mb=options.max_file_mb) as w:
            for ep in plan.episodes:
                n = 0
                for frame, task in ep.frames():
                    w.add_frame(frame, task=task)
                    n += 1
                if n != ep.length:
                    raise RoboError(f"{ep.label}: {n} frames read, {ep.length} expected")
                w.save_episode(ep.metadata)
                frames += n
                advance()
        atomic.replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        lock_path(tmp).unlink(missing_ok=True)  # the writer's lock of the temporary folder
    return frames
