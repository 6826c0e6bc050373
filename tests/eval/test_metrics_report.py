"""Evaluation figures: the Wilson interval and the comparison report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from robo_testing import preset

from robo.errors import RoboError
from robo.eval.metrics import summarize, wilson_interval
from robo.eval.report import report


def test_wilson_interval_known_values_and_edges() -> None:
    low, high = wilson_interval(45, 50)
    assert low == pytest.approx(0.7864, abs=1e-3) and high == pytest.approx(0.9565, abs=1e-3)
    for k, n in [(0, 50), (50, 50), (1, 1), (0, 1)]:
        low, high = wilson_interval(k, n)
        assert 0.0 <= low <= k / n <= high <= 1.0
    assert wilson_interval(50, 50)[0] == pytest.approx(0.9287, abs=1e-3)


def test_summarize_counts_success_collision_and_latency() -> None:
    eps = [{"success": i < 3, "collision": i == 3, "return": float(i < 3), "length": 10 + i,
            "chunk_latency_ms": [1.0, 2.0, 3.0]} for i in range(4)]
    m = summarize(eps)
    assert m["success_rate"] == 0.75 and m["collision_rate"] == 0.25 and m["mean_length"] == 11.5
    assert m["latency_ms_p50"] == 2.0 and m["success_ci_low"] < 0.75 < m["success_ci_high"]


def test_report_table_metrics_and_chart(tmp_path: Path) -> None:
    for policy, wins in [("bc", 20), ("flow", 50)]:
        d = tmp_path / "eval" / policy
        d.mkdir(parents=True)
        eps = [{"success": i < wins, "collision": i >= wins, "return": 0.0, "length": 40,
                "chunk_latency_ms": [5.0]} for i in range(50)]
        (d / "metrics.json").write_text(json.dumps({**summarize(eps), "policy": policy}))
    options = preset("report")
    figures = report(tmp_path / "eval", ["bc", "flow"], tmp_path / "rep", options)
    assert figures == {"bc.success_rate": 0.4, "flow.success_rate": 1.0}
    table = (tmp_path / "rep" / "report.md").read_text()
    assert "| bc | 40% | 28%–54% | 60% |" in table and "| flow | 100% | 93%–100% | 0% |" in table
    assert (tmp_path / "rep" / "success.png").stat().st_size > 5000
    with pytest.raises(RoboError, match="act"):
        report(tmp_path / "eval", ["bc", "act"], tmp_path / "rep", options)
