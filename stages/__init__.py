"""The stages, one module each: `robo <verb>` runs `stages/<verb>.py` (found here, no list to edit).

Each module defines `stage = Stage(...)` and a `run(cfg)`; heavy imports stay inside run().
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from pathlib import Path


@functools.cache
def stages() -> dict:
    """Verb -> Stage of every module in this package, alphabetically."""
    out = {}
    for info in sorted(pkgutil.iter_modules([str(Path(__file__).parent)]), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        stage = getattr(module, "stage", None)
        if stage is None or stage.name != info.name:
            raise RuntimeError(f"stages/{info.name}.py must define `stage = Stage({info.name!r}, ...)`")
        out[info.name] = stage
    return out
