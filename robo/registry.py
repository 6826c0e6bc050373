"""Name → implementation registries with lazy imports and "did you mean" on typos."""

from __future__ import annotations

import difflib
import importlib
from typing import Any

from robo.errors import RoboError


def suggest(name: str, choices: list[str] | tuple[str, ...]) -> str:
    """' (did you mean 'x'?)' for the nearest choice, else the list of valid ones."""
    near = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.5)
    if near:
        return f" (did you mean '{near[0]}'?)"
    return f" (valid: {', '.join(sorted(choices))})"


def load_object(target: str) -> Any:
    """Import 'package.module:Attr' — only from the table of a registry, never from user input."""
    module, _, attr = target.partition(":")
    obj = importlib.import_module(module)
    return getattr(obj, attr) if attr else obj


class Registry:
    """Maps names to 'module:Attr' strings; the module is imported on first use."""

    def __init__(self, kind: str, entries: dict[str, str]):
        self.kind = kind
        self._entries = dict(entries)
        self._loaded: dict[str, Any] = {}

    def names(self) -> list[str]:
        return sorted(self._entries)

    def __contains__(self, name: str) -> bool:
        return name in self._entries

    def get(self, name: str) -> Any:
        if name not in self._entries:
            raise RoboError(f"unknown {self.kind} '{name}'{suggest(name, self.names())}")
        if name not in self._loaded:
            self._loaded[name] = load_object(self._entries[name])
        return self._loaded[name]
