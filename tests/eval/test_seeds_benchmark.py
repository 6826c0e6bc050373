"""benchmarks/seeds.py: the multi-seed table (mean, range, pooled Wilson interval) and resuming."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from robo_testing import load_benchmark

from robo.eval.metrics import wilson_interval


def load_seeds():
    return load_benchmark("seeds")


def write_pair(out: Path, policy: str, seed: int, rate: float, modes: dict, episodes: int = 50) -> None:
    folder = out / "eval" / f"{policy}_s{seed}"
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps(
        {"success_rate": rate, "episodes": episodes, "failure_modes": modes}))


def test_the_table_pools_the_episodes_of_every_seed_and_reuses_finished_pairs(tmp_path, monkeypatch, capsys):
    seeds = load_seeds()
    write_pair(tmp_path, "act", 0, 0.80, {"missed_grasp": 0.20})
    write_pair(tmp_path, "act", 1, 0.90, {"held_at_timeout": 0.10})
    write_pair(tmp_path, "act", 2, 0.70, {"missed_grasp": 0.10, "dropped": 0.20})

    def no_run(*args, **kwargs):
        raise AssertionError("a finished pair was trained again")

    monkeypatch.setattr(subprocess, "run", no_run)
    monkeypatch.setattr(sys, "argv", ["seeds.py", "--params", "p.yaml", "--policies", "act",
                                      "--seeds", "0", "1", "2", "--out", str(tmp_path)])
    seeds.main()
    summary = json.loads((tmp_path / "seeds.json").read_text())["summary"][0]
    assert summary["per_seed"] == [0.80, 0.90, 0.70]
    assert summary["mean"] == pytest.approx(0.80)
    assert (summary["min"], summary["max"]) == (0.70, 0.90)
    assert summary["pooled"] == [120, 150]
    assert summary["ci95"] == pytest.approx(list(wilson_interval(120, 150)))
    assert summary["failure_modes"]["missed_grasp"] == pytest.approx(0.10)  # 15 of the 150 episodes
    assert summary["failure_modes"]["dropped"] == pytest.approx(10 / 150)
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("| act"))
    assert "| 80% | 90% | 70% | 80% | 70–90% |" in row and "(120/150)" in row


def test_report_keeps_the_small_files_to_commit_with_the_command_and_the_run(tmp_path, monkeypatch):
    seeds = load_seeds()
    write_pair(tmp_path / "out", "act", 0, 0.80, {"missed_grasp": 0.20})
    write_pair(tmp_path / "out", "act", 1, 0.90, {})
    argv = ["--params", "p.yaml", "--policies", "act", "--seeds", "0", "1", "--out", str(tmp_path / "out")]
    monkeypatch.setattr(sys, "argv", ["seeds.py", *argv[:2], "--report", str(tmp_path / "rep"), *argv[2:]])
    seeds.main()
    data = json.loads((tmp_path / "rep" / "seeds.json").read_text())
    assert data["command"] == "benchmarks/seeds.py " + " ".join(argv)  # where the report went left out
    assert data["summary"][0]["per_seed"] == [0.80, 0.90] and len(data["run"]["commit"]) >= 40
    assert sorted(p.name for p in (tmp_path / "rep").iterdir()) == ["act_s0.json", "act_s1.json", "seeds.json"]
    assert json.loads((tmp_path / "rep" / "act_s0.json").read_text())["success_rate"] == 0.80


def test_table_only_leaves_unfinished_pairs_alone(tmp_path, monkeypatch):
    seeds = load_seeds()
    write_pair(tmp_path, "flow", 0, 0.5, {"missed_grasp": 0.5})
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: pytest.fail("--table-only ran a command"))
    monkeypatch.setattr(sys, "argv", ["seeds.py", "--params", "p.yaml", "--policies", "flow", "act",
                                      "--seeds", "0", "1", "--out", str(tmp_path), "--table-only"])
    seeds.main()
    summary = json.loads((tmp_path / "seeds.json").read_text())["summary"]
    assert [(s["policy"], s["seeds"], s["pooled"]) for s in summary] == [("flow", [0], [25, 50])]


def test_checkpoints_of_an_earlier_run_are_evaluated_not_retrained(tmp_path, monkeypatch):
    seeds = load_seeds()
    earlier, out = tmp_path / "earlier" / "checkpoints", tmp_path / "whole"
    commands = []

    def fake_run(cmd, **kwargs):
        commands.append(cmd)
        folder = Path(next(a for a in cmd if a.startswith("paths.evaluation=")).split("=", 1)[1])
        folder.mkdir(parents=True)
        (folder / "metrics.json").write_text(json.dumps({"success_rate": 0.9, "episodes": 50, "failure_modes": {}}))

    monkeypatch.setattr(subprocess, "run", fake_run)
    monkeypatch.setattr(sys, "argv", ["seeds.py", "--params", "p.yaml", "--policies", "act", "--seeds", "0", "1",
                                      "--out", str(out), "--checkpoints", str(earlier), "--",
                                      "eval.n_action_steps=32"])
    seeds.main()
    assert [cmd[3] for cmd in commands] == ["eval", "eval"]  # python -m robo eval: no training
    assert f"paths.checkpoint={earlier / 'act_s1'}" in commands[1]
    assert "eval.n_action_steps=32" in commands[0]
    assert "train_s" not in json.loads((out / "timing" / "act_s0.json").read_text())


def test_paired_comparison_counts_episodes_gained_and_lost(tmp_path, capsys):
    paired = load_benchmark("paired")
    assert paired.mcnemar_exact(0, 5) == pytest.approx(2 / 32)
    assert paired.mcnemar_exact(3, 3) == 1.0
    for name, wins in (("before", [1, 0, 0, 1]), ("after", [1, 1, 1, 0])):
        (tmp_path / name).mkdir()
        rows = [{"seed": 100 + i, "success": bool(w), "ablation": None} for i, w in enumerate(wins)]
        rows.append({"seed": 100, "success": False, "ablation": "blank"})  # not an episode of the comparison
        (tmp_path / name / "episodes.jsonl").write_text("\n".join(json.dumps(r) for r in rows))
    paired.main([str(tmp_path / "before"), str(tmp_path / "after")])
    assert "2/4 -> 3/4, gained 2, lost 1, p = 1" in capsys.readouterr().out
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "episodes.jsonl").write_text(json.dumps({"seed": 7, "success": True}))
    with pytest.raises(SystemExit, match="different episode seeds"):
        paired.main([str(tmp_path / "before"), str(tmp_path / "other")])
