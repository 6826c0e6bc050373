"""Parameter reference from the schemas and conf/: what `robo <stage> --help` lists."""

from __future__ import annotations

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


def parameters(nodes: list[str], root: Path) -> str:
    """The reference of `nodes` as conf/ composes them: key, type, value, meaning."""
    from robo.config.compose import compose
    from robo.config.validate import validate

    cfg = validate(compose([], root))
    out = ["Parameters (values from conf/; override any with key=value):"]
    for node in nodes:
        value = cfg[node]
        schema = OmegaConf.get_type(value)
        head = f"\n  {node}"
        if node in KINDS:
            head += f"={value.name}  (choices: {', '.join(options(root, node))}; each lists its own keys)"
        out.append(head)
        rows = [(f"{node}.{key}", type_name(kind), _value(value, key), doc) for key, kind, doc in docs(schema)]
        width = max(len(r[0]) for r in rows)
        kinds = max(len(r[1]) for r in rows)
        for key, kind, val, doc in rows:
            out.append(f"    {key:<{width}}  {kind:<{kinds}}  = {val}")
            if doc:
                out.append(f"    {'':<{width}}  {doc}")
    return "\n".join(out)
