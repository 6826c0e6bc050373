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


def test_failure_modes_are_shares_of_all_episodes_and_reach_the_report(tmp_path: Path) -> None:
    modes = [None, None, "missed_grasp", "missed_grasp", "dropped"]
    eps = [{"success": m is None, "failure_mode": m, "return": 0.0, "length": 5, "chunk_latency_ms": [1.0]}
           for m in modes]
    m = summarize(eps)
    assert m["failure_modes"] == {"missed_grasp": 0.4, "dropped": 0.2}
    assert list(m["failure_modes"]) == ["missed_grasp", "dropped"]  # most frequent first
    assert m["success_rate"] + sum(m["failure_modes"].values()) == pytest.approx(1.0)
    (tmp_path / "eval" / "act").mkdir(parents=True)
    (tmp_path / "eval" / "act" / "metrics.json").write_text(json.dumps(m))
    report(tmp_path / "eval", ["act"], tmp_path / "rep", preset("report"))
    table = (tmp_path / "rep" / "report.md").read_text()
    assert "failures |" in table and "| missed_grasp 40%, dropped 20% |" in table


def test_summarize_instruction_families_wrong_objects_and_ablations() -> None:
    def ep(obj, got, success, phrasing="seen", ablation=None):
        realised = {"object": got, "target": "left"} if got else {}
        return {"success": success, "return": 0.0, "length": 5, "chunk_latency_ms": [1.0], "phrasing": phrasing,
                "ablation": ablation, "instructed": {"object": obj, "target": "left"}, "realised": realised,
                "followed": got == obj, "wrong_object": got not in (None, obj)}

    eps = [ep("red", "red", True), ep("red", "blue", False, "heldout"), ep("blue", "blue", True),
           ep("blue", None, False, "heldout"), ep("red", "green", False, ablation="swap"),
           ep("blue", "blue", True, ablation="swap")]
    m = summarize(eps)
    assert m["episodes"] == 4 and m["success_rate"] == 0.5  # ablation episodes are not counted
    assert m["wrong_object_rate"] == 0.25 and m["instruction_following_rate"] == 0.5
    assert m["success_rate_heldout"] == 0.0 and m["wrong_object_rate_heldout"] == 0.5
    red = m["per_instruction"]["object=red,target=left"]
    assert red == {"episodes": 2, "success_rate": 0.5, "instruction_following_rate": 0.5,
                   "wrong_object_rate": 0.5, "success_rate_heldout": 0.0}
    assert m["ablation_swap"] == {"episodes": 2, "success_rate": 0.5, "instruction_following_rate": 0.5,
                                  "wrong_object_rate": 0.5}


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
    headline = json.loads((tmp_path / "rep" / "metrics.json").read_text())  # what `dvc metrics show` prints
    assert set(headline) == {"bc", "flow"} and headline["bc"]["success_rate"] == 0.4
    assert set(headline["bc"]) == {"success_rate"}
    with pytest.raises(RoboError, match="act"):
        report(tmp_path / "eval", ["bc", "act"], tmp_path / "rep", options)


def test_report_shows_instruction_columns_and_families(tmp_path: Path) -> None:
    base = {"episodes": 2, "success_rate": 0.5, "success_ci_low": 0.1, "success_ci_high": 0.9, "mean_length": 9,
            "latency_ms_p50": 3.0}
    rows = {"vla": {**base, "instruction_following_rate": 1.0, "ablation_swap": {"instruction_following_rate": 0.9},
                    "per_instruction": {"expert_side=left": {"success_rate": 1.0, "instruction_following_rate": 1.0}}},
            "flow": {**base}}
    for policy, m in rows.items():
        (tmp_path / "eval" / policy).mkdir(parents=True)
        (tmp_path / "eval" / policy / "metrics.json").write_text(json.dumps(m))
    report(tmp_path / "eval", ["vla", "flow"], tmp_path / "rep", preset("report"))
    table = (tmp_path / "rep" / "report.md").read_text()
    assert "follows instruction | follows a swapped instruction |" in table and "wrong object" not in table
    assert "| vla | 50% | 10%–90% | – | 9 | 3.0 ms | 100% | 90% |" in table
    assert "| flow | 50% | 10%–90% | – | 9 | 3.0 ms | – | – |" in table
    assert "| vla | 100% (100%) |" in table and "| flow | – |" in table


def test_the_run_record_names_the_commit_and_ignores_the_pipelines_own_outputs(tmp_path: Path) -> None:
    """run.json's commit is -dirty when code or config changed, not when a run rewrote reports/ or dvc.lock."""
    from robo_testing import clone_project, git

    from robo import provenance

    repo = clone_project(tmp_path / "repo")
    head = git(repo, "rev-parse", "HEAD").stdout.strip()
    (repo / "reports" / "report" / "report.md").write_text("rewritten by a run\n")
    (repo / "dvc.lock").write_text("rewritten by a run\n")
    run = provenance.record(repo)
    assert run["commit"] == head and run["machine"]["cores"] >= 1 and run["versions"]["torch"]
    (repo / "conf" / "train" / "default.yaml").write_text("steps: 1\n")
    assert provenance.record(repo)["commit"] == head + "-dirty"


def test_the_report_states_each_policys_inputs_and_marks_the_oracle(tmp_path: Path) -> None:
    base = {"episodes": 2, "success_rate": 0.5, "success_ci_low": 0.1, "success_ci_high": 0.9, "mean_length": 9,
            "latency_ms_p50": 3.0}
    cams = ["observation.state", "observation.images.top", "observation.images.wrist"]
    rows = {"vla": {**base, "inputs": {"observations": cams, "task": "instruction"}},
            "flow_task_id": {**base, "inputs": {"observations": cams, "task": "task words"}},
            "oracle": {**base, "inputs": {"observations": ["observation.state", "observation.environment_state"],
                                          "task": None}}}
    for policy, m in rows.items():
        (tmp_path / "eval" / policy).mkdir(parents=True)
        (tmp_path / "eval" / policy / "metrics.json").write_text(json.dumps(m))
    report(tmp_path / "eval", ["vla", "flow_task_id"], tmp_path / "rep", preset("report"))
    table = (tmp_path / "rep" / "report.md").read_text()
    assert "| vla | 50% | 10%–90% | – | 9 | 3.0 ms | state, cameras top + wrist, instruction |" in table
    assert "| flow_task_id | 50% | 10%–90% | – | 9 | 3.0 ms | state, cameras top + wrist, task words |" in table
    assert "oracle" not in table
    report(tmp_path / "eval", ["vla", "oracle"], tmp_path / "rep", preset("report"))
    table = (tmp_path / "rep" / "report.md").read_text()
    assert "| oracle | 50% | 10%–90% | – | 9 | 3.0 ms | state, object poses (simulator oracle) |" in table
    assert "a real robot has no such sensor" in table


def test_each_held_out_family_gets_its_success_and_wrong_object_rate_beside_seen() -> None:
    from robo.eval.report import markdown

    def ep(phrasing, family, success, wrong):
        return {"success": success, "return": 0.0, "length": 9, "chunk_latency_ms": [1.0], "phrasing": phrasing,
                "instructed": {"object": "red"}, "followed": success, "wrong_object": wrong,
                **({"family": family} if family else {})}

    eps = [ep("seen", None, True, False), ep("seen", None, True, False),
           ep("heldout", "paraphrase", True, False), ep("heldout", "distractor", False, True),
           ep("heldout", "distractor", True, False), ep("heldout", "synonyms", False, False)]
    m = summarize(eps)
    assert m["heldout_families"] == {
        "paraphrase": {"episodes": 1, "success_rate": 1.0, "instruction_following_rate": 1.0, "wrong_object_rate": 0.0},
        "distractor": {"episodes": 2, "success_rate": 0.5, "instruction_following_rate": 0.5, "wrong_object_rate": 0.5},
        "synonyms": {"episodes": 1, "success_rate": 0.0, "instruction_following_rate": 0.0, "wrong_object_rate": 0.0}}
    table = markdown([{**m, "policy": "vla"}])
    assert "| policy | seen | paraphrase | distractor | synonyms |" in table
    assert "| vla | 100% (0%) | 100% (0%) | 50% (50%) | 0% (0%) |" in table
