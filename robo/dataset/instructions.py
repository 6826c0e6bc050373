"""Instruction templates: plain `{field}` format strings over an episode's metadata (the expert's
choices, e.g. {expert_side}). annotate phrases each recorded episode with one of a task's
`instructions`; eval instructs with those or with the held-out `heldout_instructions`.

A template never reaches into objects: no attribute or index access, conversions or format specs.
"""

from __future__ import annotations

import string
import zlib
from collections.abc import Mapping, Sequence
from typing import Any


def template_fields(template: str) -> list[str]:
    """The field names of a template; ValueError for anything but plain `{name}` fields."""
    try:
        parsed = list(string.Formatter().parse(template))
    except ValueError as exc:
        raise ValueError(f"{template!r} is not a format string ({exc})") from None
    names = []
    for _, name, spec, conversion in parsed:
        if name is None:
            continue
        if not name.isidentifier() or spec or conversion:
            raise ValueError(f"{template!r}: use plain fields like {{side}}, not {{{name}"
                             f"{'!' + conversion if conversion else ''}{':' + spec if spec else ''}}}")
        names.append(name)
    return names


def missing_fields(template: str, fields: Mapping[str, Any]) -> list[str]:
    return [n for n in template_fields(template) if n not in fields]


def render(template: str, fields: Mapping[str, Any]) -> str:
    """The template with its fields filled (every field must be present: see missing_fields)."""
    return template.format_map({n: fields[n] for n in template_fields(template)}).strip()


def pick(templates: Sequence[str], key: int) -> str:
    """A template for episode `key`: spread evenly, and not by episode order (recordings often
    alternate the expert's modes, and the phrasing must not tell the mode)."""
    return templates[zlib.crc32(f"episode {key}".encode()) % len(templates)]
