"""Python's cyclic garbage collector around a process's set-up.

A stage or worker process imports torch, MuJoCo and MLflow: about a million objects that live
until it exits. The collector walks all of them in every full collection while the imports run,
during the work, and once more at exit: ~3.5 s of a default training stage here
(docs/notes/speed.md). `begin()` turns it off for the set-up; `ready()` freezes what exists by
then (never walked again) and turns it back on, so the work's own garbage is still collected.
"""

from __future__ import annotations

import gc


def begin() -> None:
    """First thing in a process entry point (the CLI, a spawned worker): no collections while it sets up."""
    gc.disable()


def ready() -> None:
    """Set-up done: freeze its objects and collect again. A no-op unless begin() turned the
    collector off, so library code may call it in any process (a test's, for one)."""
    if not gc.isenabled():
        gc.freeze()
        gc.enable()


def end() -> None:
    """Before the process exits: what it leaves is freed by the OS, not walked once more."""
    gc.freeze()
