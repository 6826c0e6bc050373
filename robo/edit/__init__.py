"""`robo edit`: curate datasets into a new version (delete, keep, split, merge, drop or rename
features); the inputs are never modified.

Order of operations: the inputs are merged (episodes numbered across them), `keep` then `delete`
choose episodes, features are removed and renamed, and `split` cuts what remains into named
datasets. The output is built beside its final place and swapped in whole, so an interrupted edit
leaves no partial output; its `meta/robo_edit.json` records the inputs' DVC fingerprints, the
operations and where each episode came from. Crash points for the crash tests (robo/faults.py):
edit.data, edit.videos (in the output's build) and edit.swap (before it is swapped in).
"""

from __future__ import annotations

import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from robo import faults
from robo.edit.config import EditConfig
from robo.errors import RoboError

RECORD = "meta/robo_edit.json"  # in each output dataset
SPLITS = "robo_edit.json"  # at the top of a split output, beside its subsets


def edit(options: EditConfig, *, output: str | Path) -> dict[str, Any]:
    """Write the edited dataset (or, with split, one per subset under `output`); its figures."""
    from robo import atomic
    from robo.dataset.reader import DatasetMeta
    from robo.edit import build, select
    from robo.lock import writer_lock

    t0 = time.perf_counter()
    out = Path(str(output))
    sources = [DatasetMeta(p) for p in options.inputs]
    for src in sources:
        if out.resolve() == src.root.resolve() or out.resolve() in src.root.resolve().parents:
            raise RoboError(f"edit output {out}: it holds the input {src.root}; write the edit to another folder")
    check_mergeable(sources)
    rows = [e for src in sources for e in src.episodes]
    origin = [s for s, src in enumerate(sources) for _ in src.episodes]
    kept = set(range(len(rows)))
    if options.keep is not None:
        kept &= select.select(options.keep, rows, origin, "edit.keep")
    if options.delete is not None:
        kept -= select.select(options.delete, rows, origin, "edit.delete")
    if not kept:
        raise RoboError("edit: keep/delete leave no episode; nothing to write")
    positions = sorted(kept)
    check_features(sources[0], options)
    subsets = (select.split(options.split, positions, rows, origin, options.seed, "edit.split")
               if options.split else {"": positions})
    _check_output(out, options.overwrite)
    fingerprints = [_fingerprint(src.root) for src in sources]
    figures: dict[str, Any] = {"episodes_in": len(rows), "episodes_out": len(positions)}
    with writer_lock(out, "dataset"):
        atomic.clean_siblings(out, "tmp")  # what killed edits left
        tmp = atomic.sibling(out, "tmp")
        try:
            for name, members in subsets.items():
                plan = build.Plan(sources, [(origin[p], rows[p]) for p in members],
                                  list(options.remove_features), dict(options.rename_features))
                folder = tmp / name if name else tmp
                counts = build.build(plan, folder)
                atomic.write_json(folder / RECORD, _record(options, sources, fingerprints, plan, name))
                for k, v in counts.items():
                    figures[k] = figures.get(k, 0) + v
                if name:
                    figures[f"episodes_{name}"] = len(members)
            if options.split:
                atomic.write_json(tmp / SPLITS, {"subsets": {n: len(m) for n, m in subsets.items()}})
            faults.crash("edit.swap")
            atomic.replace_dir(tmp, out)
        except BaseException:
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
            raise
    figures["frames_out"] = sum(int(rows[p]["length"]) for p in positions)
    figures["wall_s"] = round(time.perf_counter() - t0, 3)
    return figures


def check_mergeable(sources: list) -> None:
    """Inputs merge when their features (names, dtypes, shapes), fps and video codecs agree; the
    first difference is a one-line error naming both folders."""
    first = sources[0]
    for other in sources[1:]:
        where = f"edit.inputs: {other.root} cannot merge with {first.root}"
        if other.fps != first.fps:
            raise RoboError(f"{where}: fps {other.fps} vs {first.fps}")
        a, b = first.features, other.features
        for key in list(a) + [k for k in b if k not in a]:
            if key not in b or key not in a:
                raise RoboError(f"{where}: feature {key!r} is only in {first.root if key in a else other.root}")
            if a[key].get("dtype") != b[key].get("dtype"):
                raise RoboError(f"{where}: feature {key!r} dtype {b[key].get('dtype')} vs {a[key].get('dtype')}")
            if list(a[key].get("shape") or []) != list(b[key].get("shape") or []):
                raise RoboError(f"{where}: feature {key!r} shape {b[key].get('shape')} vs {a[key].get('shape')}")
            for prop in ("video.codec", "video.pix_fmt"):
                va, vb = (a[key].get("info") or {}).get(prop), (b[key].get("info") or {}).get(prop)
                if va != vb:
                    raise RoboError(f"{where}: feature {key!r} {prop} {vb} vs {va}")


def check_features(src, options: EditConfig) -> None:
    from robo.dataset import layout
    from robo.registry import suggest

    names = list(src.features)
    for key in [*options.remove_features, *options.rename_features]:
        if key not in src.features:
            which = "remove_features" if key in options.remove_features else "rename_features"
            raise RoboError(f"edit.{which}: no feature {key!r} in {src.root}{suggest(key, names)}")
        if key in layout.DEFAULT_FEATURES:
            raise RoboError(f"edit: {key!r} is one of LeRobot's bookkeeping features; it cannot be removed or renamed")
    for old, new in options.rename_features.items():
        if new in src.features and new not in options.remove_features and new != old:
            raise RoboError(f"edit.rename_features: {old!r} -> {new!r}, but {new!r} is already a feature")
        if src.features[old]["dtype"] in ("video", "image"):
            layout.check_path_keys({new: src.features[old]}, "edit.rename_features")
    if set(options.remove_features) >= {k for k in names if k not in layout.DEFAULT_FEATURES}:
        raise RoboError("edit.remove_features: that removes every feature but the bookkeeping ones")


def _check_output(out: Path, overwrite: bool) -> None:
    """An existing output is replaced only if robo edit wrote it (or edit.overwrite): a recorded
    dataset named as the output by mistake is never lost."""
    if not out.exists() or not any(out.iterdir()) or overwrite:
        return
    if (out / RECORD).is_file() or (out / SPLITS).is_file():
        return
    raise RoboError(f"edit output {out}: a folder robo edit did not write is there; choose another output "
                    "folder, or set edit.overwrite=true to replace it")


def _fingerprint(root: Path) -> str | None:
    from robo.lineage import content_hash

    return content_hash(root)


def _record(options: EditConfig, sources: list, fingerprints: list, plan, name: str) -> dict:
    import dataclasses

    return {
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "inputs": [{"path": str(src.root), "dvc_md5": fp, "episodes": src.total_episodes}
                   for src, fp in zip(sources, fingerprints, strict=True)],
        "operations": dataclasses.asdict(options),
        "subset": name or None,
        # episode k of this dataset is episode `episode` of input `input`
        "episodes": [{"input": s, "episode": int(row["episode_index"])} for s, row in plan.picks],
    }
