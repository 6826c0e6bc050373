"""The per-task pipelines are DVC projects of their own: queued experiments, apply and checkout per
pipeline, on a git clone of the project shrunk through `-S` only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from robo_testing import ROOT, clone_project, git, wait_for_queue
from robo_testing import dvc as _dvc


@pytest.mark.parametrize("name", ["pick_place", "language", "language_oracle"])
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


@pytest.mark.timeout(1200)  # `dvc queue start` returns when its worker is done
def test_a_queued_sweep_of_the_pick_place_pipeline_and_apply(tmp_path: Path) -> None:
    """`dvc exp run --queue -S` inside pipelines/pick_place/ sweeps that pipeline's own params.yaml.
    The experiments run the chain up to validate (record with both cameras), whose report is a
    DVC metric: the rest of the chain is the default pipeline's, which tests/pipeline/test_dag.py runs."""
    from mlflow.tracking import MlflowClient

    repo = clone_project(tmp_path / "repo")
    here = repo / "pipelines" / "pick_place"
    _dvc(here, "exp", "run", "--queue", "validate", "-S", "record.episodes=1,2")
    _dvc(here, "queue", "start")
    wait_for_queue(here, 2)

    rows = json.loads(_dvc(here, "exp", "show", "--json").stdout)
    exps = [e for row in rows for e in (row.get("experiments") or [])]
    params = {e["name"]: e["revs"][0]["data"]["params"]["params.yaml"]["data"] for e in exps}
    found = {params[e["name"]]["record"]["episodes"]: e["revs"][0]["data"]["metrics"]["reports/validate.json"]["data"]
             for e in exps}
    assert {k: (v["episodes"], v["ok"]) for k, v in found.items()} == {1: (1, True), 2: (2, True)}, found
    # the top-level project is untouched by the sweep
    assert git(repo, "status", "--porcelain").stdout.strip() == ""

    name = next(n for n, p in params.items() if p["record"]["episodes"] == 2)
    # An experiment of some stages only: `dvc exp apply` would check out every stage's outputs and
    # refuse those that never ran (a full-pipeline experiment applies; test_dag.py applies one).
    _dvc(here, "exp", "branch", name, "two-demos")
    git(repo, "checkout", "-q", "two-demos")
    _dvc(here, "checkout", "--with-deps", "validate")  # the stage and its upstream, from this project's cache
    assert yaml.safe_load((here / "params.yaml").read_text())["record"]["episodes"] == 2
    raw = here / "data" / "raw"
    assert json.loads((raw / "meta" / "info.json").read_text())["total_episodes"] == 2
    assert json.loads((here / "reports" / "validate.json").read_text())["episodes"] == 2
    status = _dvc(here, "status", "validate").stdout
    assert "changed" not in status, status

    # the queued runs logged to the robo project's store, at the top of the clone
    client = MlflowClient(f"sqlite:///{repo / '.robo' / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("robo").experiment_id],
                              "tags.`robo.stage` = 'record'")
    assert {r.data.params["record.episodes"] for r in runs} == {"1", "2"}
    assert not (here / ".robo").exists()
