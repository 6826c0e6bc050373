"""Plugins by name, one registry per kind (env, robot, teleop, policy), imported lazily.

A plugin is a subpackage of its kind's package, e.g. `robo/policy/diffusion/`, whose
`__init__.py` exports `CONFIG`: the schema dataclass of its config node. That module stays
light (no torch or mujoco); `CONFIG.build(...)` imports the implementation. So adding one
touches only its own files: no table to edit. Outside the source tree a plugin registers
itself (`POLICIES.register("mine", MineConfig)`) or ships an entry point in the group
`robo.<kind>` (e.g. `[project.entry-points."robo.policy"] mine = "mypkg.mine:MineConfig"`).
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import keyword
import pkgutil
from typing import Any

from robo.errors import RoboError


def suggest(name: str, choices: list[str] | tuple[str, ...]) -> str:
    """' (did you mean 'x'?)' for the nearest choice, else the list of valid ones."""
    near = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.5)
    if near:
        return f" (did you mean '{near[0]}'?)"
    return f" (valid: {', '.join(sorted(choices))})"


class Registry:
    """Maps a plugin name to its config schema; see the module docstring for what a plugin is."""

    def __init__(self, kind: str, package: str):
        self.kind = kind
        self.package = package
        self._registered: dict[str, Any] = {}
        self._loaded: dict[str, Any] = {}

    def register(self, name: str, config: type) -> None:
        """Add a plugin defined outside the package (a test, a user's own module)."""
        self._registered[name] = config
        self._loaded.pop(name, None)

    def unregister(self, name: str) -> None:
        self._registered.pop(name, None)
        self._loaded.pop(name, None)

    def _subpackages(self) -> list[str]:
        spec = importlib.util.find_spec(self.package)
        paths = list(spec.submodule_search_locations or []) if spec else []
        return [m.name for m in pkgutil.iter_modules(paths) if m.ispkg and not m.name.startswith("_")]

    def _entry_points(self) -> dict[str, Any]:
        from importlib.metadata import entry_points

        return {ep.name: ep for ep in entry_points(group=f"robo.{self.kind}")}

    def names(self) -> list[str]:
        return sorted({*self._subpackages(), *self._registered, *self._entry_points()})

    def __contains__(self, name: str) -> bool:
        return name in self.names()

    def config(self, name: str) -> type:
        """The schema dataclass of plugin `name`; a one-line error with a suggestion if unknown."""
        name = str(name)
        if name in self._loaded:
            return self._loaded[name]
        if name in self._registered:
            found = self._registered[name]
        elif name.isidentifier() and not keyword.iskeyword(name) and name in self._subpackages():
            found = getattr(importlib.import_module(f"{self.package}.{name}"), "CONFIG", None)
            if found is None:
                raise RoboError(f"{self.package}.{name} is not a {self.kind} plugin: its __init__.py "
                                "exports no CONFIG")
        else:
            ep = self._entry_points().get(name)
            if ep is None:
                raise RoboError(f"unknown {self.kind} '{name}'{suggest(name, self.names())}")
            found = ep.load()
        self._loaded[name] = found
        return found
