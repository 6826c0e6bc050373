"""The collector around a process's set-up (robo/startup.py): off while it imports, back on for the work."""

from __future__ import annotations

import gc
import json
import subprocess
import sys

from robo_testing import ROOT

PROBE = r"""
import gc, json, sys
from pathlib import Path
from robo import startup
startup.begin()
import torch  # the set-up a stage process does before its work
from robo.config import compose, validate
from robo.stage import Stage
before = {"enabled": gc.isenabled(), "frozen": gc.get_freeze_count()}
seen = {}
stage = Stage("probe", "a test stage", params=[])

@stage.run
def run(view):
    seen.update(enabled=gc.isenabled(), frozen=gc.get_freeze_count())
    import weakref
    class Node: pass
    a, b = Node(), Node()
    a.other, b.other = b, a  # a cycle only the collector frees
    ref = weakref.ref(a)
    del a, b
    kept = [[] for _ in range(5000)]  # live containers enough for the automatic collections to run
    seen["cycle_freed"] = ref() is None

cfg = validate(compose(["tracking.enabled=false"], root=Path(sys.argv[1])))
stage.execute(cfg, Path(sys.argv[1]))
print(json.dumps({"before": before, "during": seen}))
"""


def test_the_set_up_runs_without_collections_and_the_work_with_them(tmp_path) -> None:
    out = subprocess.run([sys.executable, "-c", PROBE, str(ROOT)], capture_output=True, text=True, cwd=tmp_path,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    assert seen["before"] == {"enabled": False, "frozen": 0}
    during = seen["during"]
    assert during["enabled"] and during["frozen"] > 50_000  # torch's and robo's objects, out of every collection
    assert during["cycle_freed"]  # the work's own garbage is still collected


def test_ready_does_nothing_in_a_process_that_did_not_begin() -> None:
    from robo import startup

    frozen = gc.get_freeze_count()
    assert gc.isenabled()
    startup.ready()
    assert gc.isenabled() and gc.get_freeze_count() == frozen
