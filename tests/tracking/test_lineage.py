"""Lineage from dvc.lock and runs: which stage wrote a path, what it read, which run did it."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from robo.errors import RoboError
from robo.lineage import content_hashes, trace


def _out(path: str, md5: str) -> dict:
    return {"path": path, "hash": "md5", "md5": md5}


LOCK = {"schema": "2.0", "stages": {
    "stats": {"cmd": "robo stats", "deps": [_out("data/annotated", "a.dir"), _out("stages/stats.py", "code")],
              "outs": [_out("data/dataset", "d.dir")]},
    "train@bc": {"cmd": "robo train", "deps": [_out("data/dataset", "d.dir"), _out("stages/train.py", "code")],
                 "outs": [_out("data/checkpoints/bc", "c.dir"), _out("reports/train/bc/metrics.json", "tm")]},
    "eval@bc": {"cmd": "robo eval", "deps": [_out("data/checkpoints/bc", "c.dir"), _out("data/dataset", "d.dir")],
                "outs": [_out("reports/eval/bc/metrics.json", "em"), _out("reports/eval/bc/rollouts", "r.dir")]},
    "report": {"cmd": "robo report", "deps": [_out("reports/eval", "e.dir")],
               "outs": [_out("reports/report/metrics.json", "rm")]},
}}


def _run(stage: str, start: int, **outs: str) -> dict:
    return {"run_id": f"{stage}-{start}", "start_time": start,
            "tags": {"robo.stage": stage, **{f"robo.out.{k}": v for k, v in outs.items()}}}


@pytest.fixture
def project(tmp_path: Path) -> Path:
    (tmp_path / "conf").mkdir()
    (tmp_path / "conf" / "config.yaml").write_text("{}\n")
    (tmp_path / "dvc.lock").write_text(yaml.safe_dump(LOCK))
    return tmp_path


def test_trace_walks_back_through_outputs_and_matches_runs_by_hash(project: Path) -> None:
    runs = [_run("train", 1, checkpoint="c.dir"), _run("train", 5, checkpoint="other.dir"),  # another training
            _run("train", 3, checkpoint="c.dir"), _run("eval", 4, **{"evaluation/metrics.json": "em"}),
            _run("stats", 0, dataset="d.dir")]
    chain = trace(project, project / "reports" / "report" / "metrics.json", runs)
    by = {s.stage: s for s in chain}
    assert [s.stage for s in chain] == ["report", "eval@bc", "stats", "train@bc"]
    assert by["report"].parents == ["eval@bc"]  # it reads the folder reports/eval
    assert by["eval@bc"].parents == ["stats", "train@bc"]
    assert by["train@bc"].run["run_id"] == "train-3"  # the newest run that wrote these bytes
    assert by["eval@bc"].run["run_id"] == "eval-4" and by["report"].run is None


def test_a_folder_of_outputs_names_its_stage(project: Path) -> None:
    assert trace(project, project / "reports" / "eval" / "bc")[0].stage == "eval@bc"


def test_a_path_no_stage_writes_is_a_one_line_error(project: Path) -> None:
    with pytest.raises(RoboError, match=r"notes\.txt: no stage in dvc\.lock writes it"):
        trace(project, project / "notes.txt")
    (project / "dvc.lock").unlink()
    with pytest.raises(RoboError, match=r"dvc\.lock not found: run `dvc repro`"):
        trace(project, project / "data" / "dataset")


def test_a_per_task_pipeline_is_traced_from_its_own_lock(project: Path) -> None:
    task = project / "pipelines" / "pick_place"
    (task / ".dvc").mkdir(parents=True)
    lock = {"schema": "2.0", "stages": {
        "stats": {"cmd": "robo stats", "deps": [], "outs": [_out("../../pipelines/pick_place/data/dataset", "p.dir")]},
        "train@act": {"cmd": "robo train", "deps": [_out("../../pipelines/pick_place/data/dataset", "p.dir")],
                      "outs": [_out("../../pipelines/pick_place/data/checkpoints/act", "pc.dir")]}}}
    (task / "dvc.lock").write_text(yaml.safe_dump(lock))
    chain = trace(project, task / "data" / "checkpoints" / "act")
    assert [s.stage for s in chain] == ["train@act", "stats"]
    assert chain[0].outs == {"pipelines/pick_place/data/checkpoints/act": "pc.dir"}


def test_content_hashes_give_a_folder_and_each_entry(tmp_path: Path) -> None:
    (tmp_path / "out" / "sub").mkdir(parents=True)
    (tmp_path / "out" / "a.json").write_text("{}")
    (tmp_path / "out" / "sub" / "b.txt").write_text("b")
    found = content_hashes(tmp_path / "out")
    assert set(found) == {"", "a.json", "sub"} and found[""].endswith(".dir") and found["sub"].endswith(".dir")
    assert found["a.json"] == content_hashes(tmp_path / "out" / "a.json")[""] == "99914b932bd37a50b983c5e7c90ae93b"
    assert found["sub"] == content_hashes(tmp_path / "out" / "sub")[""]
    (tmp_path / "out" / "sub" / "b.txt").write_text("c")
    assert content_hashes(tmp_path / "out")[""] != found[""]
    assert content_hashes(tmp_path / "missing") == {}
