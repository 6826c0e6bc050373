"""The MLflow process beside a stage: the stage never imports MLflow, a run whose stage vanished is
FAILED, and a store that fails only once the run opens still stops a required stage (its work kept)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from robo_testing import copy_project, robo

from robo import tracking


def _runs(uri: str, experiment: str = "robo"):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri)
    return client.search_runs([client.get_experiment_by_name(experiment).experiment_id])


def test_a_stage_process_logs_without_importing_mlflow(project: Path) -> None:
    uri = f"sqlite:///{project / 'store.db'}"
    code = f"""
import sys
from robo import tracking
from robo.config.compose import compose
from robo.config.validate import validate
from robo.stage import Stage
from pathlib import Path
cfg = validate(compose(["tracking.uri={uri}", "train.steps=7"], root=Path({str(project)!r})))
stage = Stage("probe", "a test stage", params=["train"])
stage.run(lambda view: (tracking.log_metrics({{"loss": 0.5}}, step=3), {{"answer": 42}})[1])
stage.execute(cfg, Path({str(project)!r}))
print("mlflow" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], cwd=project, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"  # MLflow ran in the tracking process only
    (run,) = _runs(uri)
    assert run.info.status == "FINISHED" and run.data.params["train.steps"] == "7"
    assert run.data.metrics["answer"] == 42 and run.data.metrics["loss"] == 0.5


def test_a_run_whose_stage_went_away_is_marked_failed(tmp_path: Path) -> None:
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    worker = tracking.Worker({"uri": uri, "experiment": "robo", "name": "gone", "tags": {"robo.stage": "gone"}})
    worker.send({"op": "params", "params": {"a": "1"}})
    worker.proc.stdin.close()  # the stage died: no `end`
    assert worker.proc.wait(timeout=120) == 0
    (run,) = _runs(uri)
    assert run.info.status == "FAILED" and run.data.params == {"a": "1"}


def test_a_store_that_fails_once_the_run_opens_stops_a_required_stage_after_its_work(tmp_path: Path) -> None:
    project = copy_project(tmp_path / "p")
    (tmp_path / "notes.db").write_text("not a database\n" * 100)
    uri = f"sqlite:///{tmp_path / 'notes.db'}"  # no server to ask first: only MLflow finds out
    t0 = time.monotonic()
    out = robo("calibrate", f"tracking.uri={uri}", cwd=project)
    assert time.monotonic() - t0 < 120
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 1 and lines[-1].startswith("error: tracking store"), out.stderr
    assert uri in lines[-1] and "tracking.required=false" in lines[-1]
    assert (project / "data" / "calibration" / "sim_arm_0.json").is_file()  # what it computed is kept
    out = robo("calibrate", f"tracking.uri={uri}", "tracking.required=false", cwd=project)
    assert out.returncode == 0 and "going on without tracking" in out.stderr, out.stderr
