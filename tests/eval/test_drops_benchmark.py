"""benchmarks/drops.py: drops binned by the held width and by the step in the chunk."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from robo_testing import load_benchmark


def load_drops():
    return load_benchmark("drops")


def write_eval(folder: Path, episodes: list[dict], chunk: int = 31) -> Path:
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps({"inference": {"n_action_steps": chunk}}))
    (folder / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    return folder


def episode(width, mode=None, released=None, ablation=None):
    return {"success": mode is None, "failure_mode": mode, "held_width": width, "released_at": released,
            "ablation": ablation}


def test_drops_are_binned_by_width_and_by_the_step_after_a_chunk_boundary(tmp_path):
    drops = load_drops()
    a = write_eval(tmp_path / "a", [
        episode(0.0154, released=130), episode(0.0155, released=131),
        episode(0.0212, "dropped", released=94),   # action 93: the first of the fourth chunk
        episode(0.0208, "dropped", released=105),  # 11 steps into it
        episode(0.0180, "dropped", released=124 + 20),
        episode(None, "missed_grasp"),
        episode(0.0212, "dropped", released=94, ablation="blank"),  # ablations are left out
    ])
    b = write_eval(tmp_path / "b", [episode(0.0200, "dropped", released=17)], chunk=16)  # step 16: the second chunk
    rows = drops.load(a) + drops.load(b)
    assert len(rows) == 7
    text = drops.tables(rows)
    assert "| < 17 mm | 2 | 100% | 0% |" in text
    assert "| 17–19 mm | 1 | 0% | 100% |" in text
    assert "| ≥ 19 mm | 3 | 0% | 100% |" in text
    assert "1 of 7 episodes never lifted the cube." in text
    assert "| 0–11 | 3 (at random: 1.9) |" in text  # 12/31 + 12/31 + 12/31 + 12/16 = 1.91...
    assert "| 12 or more | 1 (at random: 2.1) |" in text


def test_an_eval_without_the_details_is_refused_with_its_file(tmp_path):
    drops = load_drops()
    old = write_eval(tmp_path / "old", [{"success": True, "failure_mode": None}])
    with pytest.raises(SystemExit, match=r"old/episodes.jsonl: no held_width"):
        drops.load(old)
