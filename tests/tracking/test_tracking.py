"""MLflow tracking of a stage run in a temporary store, and DVC-composition parity."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf
from robo_testing import copy_project, robo

from robo import tracking
from robo.config.compose import compose, write_params
from robo.config.validate import validate
from robo.stage import Stage


def test_stage_run_recorded_with_tags_params_and_metrics(project: Path, monkeypatch) -> None:
    from mlflow.tracking import MlflowClient

    uri = f"sqlite:///{project / 'store.db'}"
    cfg = validate(compose(["train.steps=11", f"tracking.uri={uri}", "tracking.experiment=t"], root=project))
    seen = {}
    stage = Stage("probe", "a test stage", params=["train"])

    @stage.run
    def run(view):
        seen["steps"] = view.train.steps
        tracking.log_metrics({"loss": 0.5}, step=1)
        tracking.log_metrics({"loss": 0.25}, step=2)
        return {"answer": 42, "sync@300ms.idle_share": 0.5}  # deploy's figures: MLflow takes no '@'

    monkeypatch.setenv("ROBO_GROUP", "g-1")
    monkeypatch.setenv("DVC_STAGE", "probe@x")
    monkeypatch.setenv("DVC_EXP_NAME", "exp-abc")
    figures = stage.execute(cfg, project)
    assert seen["steps"] == 11 and figures["answer"] == 42
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("t")
    (run_,) = client.search_runs([exp.experiment_id])
    tags, params, metrics = run_.data.tags, run_.data.params, run_.data.metrics
    assert tags["robo.stage"] == "probe" and tags["robo.dvc_stage"] == "probe@x"
    assert tags["robo.dvc_exp"] == "exp-abc" and tags["robo.group"] == "g-1"
    assert len(tags["robo.params_hash"]) == 16 and tags["robo.git_commit"]
    assert params["train.steps"] == "11" and "policy.name" not in params  # only declared nodes
    assert metrics["answer"] == 42 and metrics["sync/300ms.idle_share"] == 0.5
    history = client.get_metric_history(run_.info.run_id, "loss")
    assert [m.value for m in sorted(history, key=lambda m: m.step)] == [0.5, 0.25]
    assert run_.info.status == "FINISHED"


def test_failed_stage_marks_run_failed(project: Path) -> None:
    from mlflow.tracking import MlflowClient

    uri = f"sqlite:///{project / 'store.db'}"
    cfg = validate(compose([f"tracking.uri={uri}"], root=project))
    stage = Stage("boom", "fails", params=[])
    stage.run(lambda view: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        stage.execute(cfg, project)
    client = MlflowClient(uri)
    (run_,) = client.search_runs([client.get_experiment_by_name("robo").experiment_id])
    assert run_.info.status == "FAILED"


def test_default_store_is_sqlite_inside_project(project: Path) -> None:
    assert tracking.store_uri(project) == f"sqlite:///{(project / '.robo' / 'mlflow.db').resolve()}"
    cfg = validate(compose([], root=project))
    assert cfg.tracking.uri is None and cfg.tracking.enabled


def test_dvc_experiment_runs_log_to_the_real_project_and_group_by_baseline(tmp_path: Path, monkeypatch) -> None:
    """A queued experiment runs in a temporary copy; DVC_ROOT names the project that owns it."""
    real, copy = tmp_path / "real", tmp_path / "real" / ".dvc" / "tmp" / "exps" / "x1"
    (real / ".dvc").mkdir(parents=True)
    (real / "conf").mkdir()
    (real / "conf" / "config.yaml").write_text("{}\n")
    copy.mkdir(parents=True)
    monkeypatch.delenv("ROBO_GROUP", raising=False)
    monkeypatch.setenv("DVC_STAGE", "train@bc")
    monkeypatch.setenv("DVC_ROOT", str(real))
    monkeypatch.setenv("DVC_EXP_BASELINE_REV", "0123456789abcdef0123")
    assert tracking.store_root(copy) == real
    assert tracking.run_group() == "dvc-exp-0123456789ab"
    monkeypatch.setenv("ROBO_GROUP", "mine")
    assert tracking.run_group() == "mine"
    # a per-task pipeline is a DVC project inside the robo project: the robo project's store
    task = real / "pipelines" / "pick_place"
    (task / ".dvc").mkdir(parents=True)
    monkeypatch.setenv("DVC_ROOT", str(task))
    assert tracking.store_root(copy) == real
    monkeypatch.setenv("DVC_ROOT", str(tmp_path / "not-a-dvc-project"))
    assert tracking.store_root(copy) == copy


def test_tracking_disabled_is_silent(project: Path) -> None:
    cfg = validate(compose(["tracking=off"], root=project))
    stage = Stage("quiet", "no tracking", params=[])
    stage.run(lambda view: {"x": 1})
    assert stage.execute(cfg, project)["x"] == 1
    assert not (project / ".robo").exists()


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_robo_compose_equals_dvc_exp_run_composition(tmp_path: Path) -> None:
    repo = copy_project(tmp_path / "repo")
    (repo / "params.yaml").unlink()
    (repo / "dvc.yaml").write_text(
        "stages:\n  echo:\n    cmd: cp params.yaml seen.yaml\n    params: [train]\n    outs: [seen.yaml]\n"
    )
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t"}
    dvc = [sys.executable, "-m", "dvc"]

    def sh(*cmd):
        out = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr + out.stdout
        return out

    sh("git", "init", "-q")
    sh(*dvc, "init", "-q")
    sh(*dvc, "config", "hydra.enabled", "true")
    write_params(repo / "params.yaml", [], repo)
    sh("git", "add", "-A")
    sh("git", "commit", "-qm", "init")
    sh(*dvc, "exp", "run", "-S", "train.steps=7", "-S", "policy=flow")
    dvc_text = (repo / "params.yaml").read_text()
    ours = robo("compose", "train.steps=7", "policy=flow", "-o", "ours.yaml", cwd=repo)
    assert ours.returncode == 0, ours.stderr
    assert (repo / "ours.yaml").read_text() == dvc_text
    assert OmegaConf.load(repo / "ours.yaml").policy.name == "flow"
