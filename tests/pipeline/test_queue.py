"""DVC's experiment queue on a fresh clone of the project (its own module, so that pytest-xdist can
run it beside the DAG module's long tests)."""

from __future__ import annotations

from robo_testing import clone_project, wait_for_queue
from robo_testing import dvc as _dvc


def test_a_first_parallel_queue_on_a_fresh_clone_logs_every_experiment(tmp_path) -> None:
    """`dvc queue start -j 4` before the project's tracking store exists: each experiment's
    first use of the store used to race MLflow's schema migration."""

    from mlflow.tracking import MlflowClient

    repo = clone_project(tmp_path / "fresh")
    assert not (repo / ".robo").exists()
    _dvc(repo, "exp", "run", "--queue", "calibrate", "-S", "robot.id=arm_a,arm_b,arm_c,arm_d")
    _dvc(repo, "queue", "start", "-j", "4")
    wait_for_queue(repo, 4, timeout=600)
    client = MlflowClient(f"sqlite:///{repo / '.robo' / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("robo").experiment_id])
    assert {r.data.params["robot.id"] for r in runs} == {"arm_a", "arm_b", "arm_c", "arm_d"}
    assert {r.info.status for r in runs} == {"FINISHED"}
