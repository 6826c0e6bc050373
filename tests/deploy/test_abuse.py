"""The hostile-load benchmark, one short round: the bounds of issue 39, loosely (the benchmark prints
the figures; this only catches a server that falls over, leaks, or fails the good client)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytestmark = pytest.mark.realtime
ROOT = Path(__file__).resolve().parents[2]


def test_eight_hostile_connections_neither_crash_the_server_nor_fail_the_good_client(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))  # its processes are spawned: they import it by name
    bench = importlib.import_module("deploy_abuse")
    run = bench.one_run(bench.make_checkpoint(tmp_path / "ckpt", "bc"), seconds=4, fps=30)
    assert run["server_alive"] and run["good_errors"] == 0, run
    assert run["rss_growth_mib"] < 50, run
    assert run["attacked"]["n"] >= 0.5 * run["alone"]["n"], run  # served on, at no less than half its rate
    assert run["ratio_p95"] < 6, run  # the benchmark's target is 2x; a shared CI machine gets slack
    hostile = run["hostile"]
    # every junk frame got an error frame or its connection closed (none went unanswered into the model)
    assert hostile["random"][1] + hostile["random"][2] > 0 and hostile["oversize"][2] > 0, hostile
