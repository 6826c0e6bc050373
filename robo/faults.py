"""Crash points for the crash tests, behind one switch that production never sets.

    ROBO_TEST_FAULTS="writer.videos:2,checkpoint.written" robo ...

Each comma-separated entry names a point (and, for points that take one, a detail such as the episode
index); `crash(point, detail)` kills the process there with SIGKILL, as a power cut or the OOM killer
would. With the variable unset, which is always the case outside tests/dataset/test_crash.py and
tests/train/test_checkpoint_crash.py, it does nothing. The points: writer.<step>:<episode> (a dataset
save's steps: journal, videos, data, episodes) and checkpoint.<point> (files, written, exchanged).
"""

from __future__ import annotations

import os
import signal

SWITCH = "ROBO_TEST_FAULTS"


def crash(point: str, detail: object = None) -> None:
    spec = os.environ.get(SWITCH)
    if not spec:
        return
    if (point if detail is None else f"{point}:{detail}") in spec.split(","):
        os.kill(os.getpid(), signal.SIGKILL)
