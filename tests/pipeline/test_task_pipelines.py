"""The per-task pipelines are DVC projects of their own: queued experiments, apply and checkout per
pipeline, on a git clone of the project shrunk through `-S` only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from robo_testing import ROOT, clone_project, git, wait_for_queue
from robo_testing import dvc as _dvc

# pick_place with both cameras, shrunk: one policy, two demonstrations, two training steps, no deploy
TINY = [
    "record.episodes=2",
    "train.steps=2",
    "train.batch_size=4",
    "train.save_every=2",
    "train.log_every=1",
    "eval.videos=0",
    "eval.workers=1",
    "eval.camera_codec=false",
    "pipeline.policies=[bc]",
    "pipeline.deployed=[]",
]


@pytest.mark.parametrize("name", ["pick_place", "language"])
def test_each_task_pipeline_is_its_own_dvc_project(name: str) -> None:
    from robo.config.pipelines import project_problems

    assert project_problems(ROOT, name) == []
    assert (ROOT / "pipelines" / name / ".dvc" / ".gitignore").read_text().split() == ["/config.local", "/tmp",
                                                                                      "/cache"]


def test_the_top_level_project_sees_only_its_own_stages(tmp_path: Path) -> None:
    repo = clone_project(tmp_path / "repo")
    stages = _dvc(repo, "stage", "list").stdout
    assert "train@bc" in stages and "pick_place" not in stages, stages
    shown = _dvc(repo, "metrics", "show")  # the committed run's figures, nothing from unrun pipelines
    assert "failed to load" not in shown.stderr + shown.stdout and "reports/report/metrics.json" in shown.stdout


@pytest.mark.timeout(1800)  # `dvc queue start` returns when its worker is done: both experiments
def test_a_queued_sweep_of_the_pick_place_pipeline_and_apply(tmp_path: Path) -> None:
    """`dvc exp run --queue -S` inside pipelines/pick_place/ sweeps that pipeline's own params.yaml."""
    from mlflow.tracking import MlflowClient

    repo = clone_project(tmp_path / "repo")
    here = repo / "pipelines" / "pick_place"
    tiny = [a for o in TINY for a in ("-S", o)]
    # two experiments on one worker: the second takes all but eval and report from DVC's run cache
    _dvc(here, "exp", "run", "--queue", "-S", "eval.episodes=1,2", *tiny)
    _dvc(here, "queue", "start")
    wait_for_queue(here, 2)

    rows = json.loads(_dvc(here, "exp", "show", "--json").stdout)
    exps = [e for row in rows for e in (row.get("experiments") or [])]
    found = {}
    for exp in exps:
        data = exp["revs"][0]["data"]
        asked = data["params"]["params.yaml"]["data"]["eval"]["episodes"]
        found[asked] = data["metrics"]["reports/eval/bc/metrics.json"]["data"]["episodes"]
        assert "reports/train/bc/metrics.json" in data["metrics"]
    assert found == {1: 1, 2: 2}, found
    # the top-level params.yaml is untouched by the sweep
    assert git(repo, "status", "--porcelain").stdout.strip() == ""

    params = {e["name"]: e["revs"][0]["data"]["params"]["params.yaml"]["data"] for e in exps}
    name = next(n for n, p in params.items() if p["eval"]["episodes"] == 2)
    _dvc(here, "exp", "apply", name)  # exits 0: the DVC project holds only this pipeline's outputs
    applied = yaml.safe_load((here / "params.yaml").read_text())
    assert applied["eval"]["episodes"] == 2 and applied["pipeline"]["policies"] == ["bc"]
    data = here / "data"
    assert (data / "checkpoints" / "bc" / "model.safetensors").is_file()  # checked out from its cache
    assert json.loads((here / "reports" / "eval" / "bc" / "metrics.json").read_text())["episodes"] == 2
    status = _dvc(here, "status").stdout
    assert "changed" not in status, status

    # the queued runs logged to the robo project's store, at the top of the clone
    client = MlflowClient(f"sqlite:///{repo / '.robo' / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("robo").experiment_id],
                              "tags.`robo.stage` = 'eval'")
    assert {r.data.params["eval.episodes"] for r in runs} == {"1", "2"}
    assert not (here / ".robo").exists()
