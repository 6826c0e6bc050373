"""Which episodes an edit operation names: indices and ranges, a file of them, a query over the
episode table, the episodes a validate report names; and deterministic splits.

A selection is a mapping with any of `episodes`, `file`, `where`, `flagged`; an episode is
selected when it satisfies every part given. A list of selections selects their union. Nothing
in a selection is executed: `where` is data (field -> {operator: value}), not an expression.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from robo.errors import RoboError

PARTS = ("episodes", "file", "where", "flagged")
OPS = {
    "eq": lambda a, b: a == b, "ne": lambda a, b: a != b,
    "lt": lambda a, b: a is not None and a < b, "le": lambda a, b: a is not None and a <= b,
    "gt": lambda a, b: a is not None and a > b, "ge": lambda a, b: a is not None and a >= b,
    "in": lambda a, b: a in b, "not_in": lambda a, b: a not in b,
    "contains": lambda a, b: a is not None and b in a,
}
LEVELS = ("errors", "warnings", "any")
_RANGE = re.compile(r"^\s*(-?\d*)\s*:\s*(-?\d*)\s*$")
_FINDING = re.compile(r"^episode (\d+):")


def episode_fields(row: dict, dataset: int) -> dict[str, Any]:
    """What `where` can ask of an episode: its table's scalar columns, `task` (its first), `tasks`,
    `dataset` (which input, from 0), and `metadata.<key>` for the recorder's per-episode metadata."""
    out: dict[str, Any] = {k: v for k, v in row.items() if not k.startswith(("stats/", "meta/"))}
    tasks = list(row.get("tasks") or [])
    out["tasks"], out["task"], out["dataset"] = tasks, (tasks[0] if tasks else None), dataset
    raw = row.get("metadata")
    meta = json.loads(raw) if isinstance(raw, str) and raw else {}
    out.pop("metadata", None)
    for key, value in _flatten(meta, "metadata"):
        out[key] = value
    return out


def _flatten(obj: Any, prefix: str):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _flatten(v, f"{prefix}.{k}")
    else:
        yield prefix, obj


def parse_indices(items: Any, n: int, where: str) -> set[int]:
    """Indices and 'a:b' ranges (end exclusive, either end may be left out, negatives count from
    the end) into a set; anything else, or an index outside 0..n-1, is a one-line error."""
    if isinstance(items, (int, str)):
        items = [items]
    out: set[int] = set()
    for item in items or []:
        if isinstance(item, bool):
            raise RoboError(f"{where}: {item!r} is not an episode index or an 'a:b' range")
        if isinstance(item, int) or (isinstance(item, str) and re.fullmatch(r"\s*-?\d+\s*", item)):
            i = int(item)
            i = i + n if i < 0 else i
            if not 0 <= i < n:
                raise RoboError(f"{where}: episode {item} is not in the dataset (it has episodes 0..{n - 1})")
            out.add(i)
            continue
        m = _RANGE.match(str(item))
        if not m:
            raise RoboError(f"{where}: {item!r} is not an episode index or an 'a:b' range")
        lo = int(m.group(1)) if m.group(1) else 0
        hi = int(m.group(2)) if m.group(2) else n
        lo, hi = (lo + n if lo < 0 else lo), (hi + n if hi < 0 else hi)
        if lo > hi or lo < 0 or hi > n:
            raise RoboError(f"{where}: range {item!r} is outside the dataset's episodes 0..{n - 1}")
        out.update(range(lo, hi))
    return out


def read_index_file(path: str | Path, n: int, where: str) -> set[int]:
    """A file of episode indices: JSON or YAML list, or text with one index or range per line
    (commas also separate; '#' starts a comment)."""
    import yaml

    p = Path(str(path))
    if not p.is_file():
        raise RoboError(f"{where}: {p} not found; give a file of episode indices (one per line, or a JSON/YAML list)")
    text = p.read_text()
    if p.suffix in (".json", ".yaml", ".yml"):
        try:
            items = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise RoboError(f"{where}: {p} is not valid YAML/JSON ({str(e).splitlines()[0]})") from None
        if not isinstance(items, list):
            raise RoboError(f"{where}: {p} must hold a list of episode indices")
    else:
        items = [tok.strip() for line in text.splitlines() for tok in line.split("#", 1)[0].split(",")]
        items = [t for t in items if t]
    return parse_indices(items, n, f"{where} ({p})")


def flagged(spec: Any, where: str) -> set[tuple[int, int]]:
    """(input, episode) pairs a `robo validate` report names: {report: path, level: errors |
    warnings | any, dataset: which input it checked (0)}."""
    if isinstance(spec, str):
        spec = {"report": spec}
    if not isinstance(spec, dict) or "report" not in spec:
        raise RoboError(f"{where}: give {{report: <validate report JSON>, level: errors|warnings|any}}")
    extra = [k for k in spec if k not in ("report", "level", "dataset")]
    if extra:
        raise RoboError(f"{where}.{extra[0]}: unknown key (report, level, dataset)")
    level, dataset = spec.get("level", "any"), int(spec.get("dataset", 0))
    if level not in LEVELS:
        raise RoboError(f"{where}.level: {level!r} is not one of {', '.join(LEVELS)}")
    path = Path(str(spec["report"]))
    try:
        report = json.loads(path.read_text())
    except FileNotFoundError:
        raise RoboError(f"{where}.report: {path} not found; run robo validate first") from None
    except json.JSONDecodeError as e:
        raise RoboError(f"{where}.report: {path} is not valid JSON ({e})") from None
    kinds = {"errors": ["errors"], "warnings": ["warnings"], "any": ["errors", "warnings"]}[level]
    out = set()
    for kind in kinds:
        for finding in report.get(kind, []):
            m = _FINDING.match(str(finding.get("message", "")))
            if m:
                out.add((dataset, int(m.group(1))))
    return out


def matches(fields: dict[str, Any], where: dict, label: str) -> bool:
    for key, cond in where.items():
        if not isinstance(cond, dict):
            cond = {"eq": cond}
        if key not in fields:
            from robo.registry import suggest

            raise RoboError(f"{label}.{key}: no such episode field{suggest(str(key), sorted(fields))}")
        for op, value in cond.items():
            if op not in OPS:
                from robo.registry import suggest

                raise RoboError(f"{label}.{key}.{op}: unknown operator{suggest(str(op), sorted(OPS))}")
            if op in ("in", "not_in") and not isinstance(value, (list, tuple)):
                raise RoboError(f"{label}.{key}.{op}: needs a list, got {value!r}")
            try:
                if not OPS[op](fields[key], value):
                    return False
            except TypeError:
                raise RoboError(f"{label}.{key}.{op}: cannot compare the episode's {fields[key]!r} with "
                                f"{value!r}") from None
    return True


def select(spec: Any, rows: list[dict], sources: list[int], label: str) -> set[int]:
    """Positions (0..len(rows)-1) of the episodes that `spec` (a selection or a list of them) names."""
    if isinstance(spec, (list, tuple)):
        out: set[int] = set()
        for k, part in enumerate(spec):
            out |= select(part, rows, sources, f"{label}[{k}]")
        return out
    if not isinstance(spec, dict) or not spec:
        raise RoboError(f"{label}: a selection is a mapping of {', '.join(PARTS)} (or a list of them), got {spec!r}")
    unknown = [k for k in spec if k not in PARTS]
    if unknown:
        from robo.registry import suggest

        raise RoboError(f"{label}.{unknown[0]}: not a selection part{suggest(str(unknown[0]), PARTS)}")
    n = len(rows)
    chosen = set(range(n))
    if spec.get("episodes") is not None:
        chosen &= parse_indices(spec["episodes"], n, f"{label}.episodes")
    if spec.get("file") is not None:
        chosen &= read_index_file(spec["file"], n, f"{label}.file")
    if spec.get("flagged") is not None:
        pairs = flagged(spec["flagged"], f"{label}.flagged")
        chosen = {i for i in chosen if (sources[i], int(rows[i]["episode_index"])) in pairs}
    if spec.get("where") is not None:
        where = spec["where"]
        if not isinstance(where, dict):
            raise RoboError(f"{label}.where: a mapping of field -> {{operator: value}}, got {where!r}")
        chosen = {i for i in chosen if matches(episode_fields(rows[i], sources[i]), where, f"{label}.where")}
    return chosen


def split(spec: dict, positions: list[int], rows: list[dict], sources: list[int], seed: int,
          label: str) -> dict[str, list[int]]:
    """{name: positions} of each subset of `positions` (the episodes the edit keeps, indices into
    `rows`): fractions of a seeded shuffle (in order of the names, the last one taking what rounding
    leaves when they sum to 1) or selections; each subset keeps the dataset's order. Subsets that
    overlap are an error."""
    if not isinstance(spec, dict) or not spec:
        raise RoboError(f"{label}: a mapping of subset name -> fraction or selection, e.g. {{train: 0.9, val: 0.1}}")
    names = [str(k) for k in spec]
    for name in names:
        if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*", name) or ".." in name:
            raise RoboError(f"{label}.{name}: a subset name becomes a folder; use letters, digits, '_', '.', '-'")
    fractions = {k: v for k, v in spec.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    out: dict[str, list[int]] = {}
    if fractions:
        if len(fractions) != len(spec):
            raise RoboError(f"{label}: give every subset a fraction, or every subset a selection, not both")
        bad = [k for k, v in fractions.items() if not 0 < v <= 1]
        total = sum(fractions.values())
        if bad or total > 1 + 1e-9:
            raise RoboError(f"{label}: fractions must be in (0, 1] and sum to at most 1, got {dict(fractions)}")
        order = list(np.random.default_rng(int(seed)).permutation(len(positions)))
        bounds = np.round(np.cumsum(list(fractions.values())) * len(positions)).astype(int)
        if abs(total - 1) < 1e-9:
            bounds[-1] = len(positions)
        lo = 0
        for name, hi in zip(fractions, bounds, strict=True):
            out[str(name)] = sorted(positions[i] for i in order[lo:hi])
            lo = hi
    else:  # selections name episodes as keep and delete do; those the edit dropped are not in any subset
        kept = set(positions)
        for name, sel in spec.items():
            out[str(name)] = sorted(kept & select(sel, rows, sources, f"{label}.{name}"))
    seen: dict[int, str] = {}
    for name, members in out.items():
        for p in members:
            if p in seen:
                raise RoboError(f"{label}: episode {p} is in both {seen[p]!r} and {name!r}; subsets must not overlap")
            seen[p] = name
        if not members:
            raise RoboError(f"{label}.{name}: the subset has no episodes")
    return out
