"""Parameter reference from the schemas and conf/: what `robo <stage> --help` lists."""

from __future__ import annotations

import functools
import typing
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from robo.config.schema import KINDS, docs


def type_name(kind: Any) -> str:
    """`Optional[list[int]]` -> 'list[int] | null'."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        names = [type_name(a) for a in args if a is not type(None)]
        return " | ".join(names) + (" | null" if type(None) in args else "")
    if origin in (list, tuple):
        return f"list[{', '.join(type_name(a) for a in args)}]"
    if origin is dict:
        return f"dict[{', '.join(type_name(a) for a in args)}]"
    return getattr(kind, "__name__", str(kind))


def _value(node: Any, key: str) -> str:
    value = OmegaConf.select(node, key)
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value)
    if isinstance(value, bool):
        return str(value).lower()
    return "null" if value is None else str(value).replace("'", "").replace("True", "true").replace("False", "false")


def options(root: Path, group: str) -> list[str]:
    """The YAML options of a config group under conf/."""
    return sorted(p.stem for p in (root / "conf" / group).glob("*.yaml"))


@functools.lru_cache(maxsize=64)
def _composed(root: Path, overrides: tuple[str, ...]) -> Any:
    """conf/ composed and validated, once per set of overrides (the docs' pages ask for it 30 times)."""
    from robo.config.compose import compose
    from robo.config.validate import validate

    return validate(compose(list(overrides), root))


def reference(nodes: list[str], root: Path, overrides: tuple[str, ...] = ()) -> list[tuple[str, str, list[tuple]]]:
    """Per node: its name, a note on its choices (plugin kinds), and its (key, type, value, meaning)
    rows, as conf/ composes them (with `overrides`, e.g. policy=act)."""
    cfg = _composed(root, tuple(overrides))
    out = []
    for node in nodes:
        value = cfg[node]
        schema = OmegaConf.get_type(value)
        note = f"={value.name}  (choices: {', '.join(options(root, node))}; each lists its own keys)" \
            if node in KINDS else ""
        rows = [(f"{node}.{key}", type_name(kind), _value(value, key), doc) for key, kind, doc in docs(schema)]
        out.append((node, note, rows))
    return out


def parameters(nodes: list[str], root: Path) -> str:
    """The reference of `nodes` as conf/ composes them: key, type, value, meaning (`robo <stage> --help`)."""
    out = ["Parameters (values from conf/; override any with key=value):"]
    for node, note, rows in reference(nodes, root):
        out.append(f"\n  {node}{note}")
        width = max(len(r[0]) for r in rows)
        kinds = max(len(r[1]) for r in rows)
        for key, kind, val, doc in rows:
            out.append(f"    {key:<{width}}  {kind:<{kinds}}  = {val}")
            if doc:
                out.append(f"    {'':<{width}}  {doc}")
    return "\n".join(out)


def markdown(nodes: list[str], root: Path, overrides: tuple[str, ...] = (), headings: bool = True) -> str:
    """The same reference as a markdown table per node (the docs site's parameter pages)."""

    def cell(text: str) -> str:
        return text.replace("|", "\\|").replace("\n", " ")

    out = []
    for node, note, rows in reference(nodes, root, overrides):
        out += [f"### `{node}`", ""] if headings else []
        if note and headings:
            out += [f"`{node}{note.split('  ')[0]}` in conf/; choices: {note.split('choices: ')[1].split(';')[0]}.", ""]
        out += ["| key | type | value in conf/ | meaning |", "|---|---|---|---|"]
        # a pipe inside a code span stays escaped in Python-Markdown's tables: types and values go plain
        out += [f"| `{key}` | {cell(kind)} | {cell(val) if '|' in val else f'`{val}`'} | {cell(doc)} |"
                for key, kind, val, doc in rows]
        out.append("")
    return "\n".join(out)
