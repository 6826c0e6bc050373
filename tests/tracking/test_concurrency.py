"""The tracking store under parallel first use, a server that is down, and a busy database."""

from __future__ import annotations

import socket
import sqlite3
import subprocess
import threading
import time

from robo_testing import copy_project, robo, robo_cmd


def runs(project):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(f"sqlite:///{project / '.robo' / 'mlflow.db'}")
    return client.search_runs([client.get_experiment_by_name("robo").experiment_id])


def test_eight_stages_at_once_on_a_fresh_project_all_log(tmp_path):
    """Before, MLflow's schema migration raced itself: 5 of 6 failed with 'duplicate column'."""
    project = copy_project(tmp_path / "p")
    assert not (project / ".robo").exists()
    procs = [subprocess.Popen(robo_cmd("calibrate", f"robot.id=arm_{i}"), cwd=project, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for i in range(8)]
    errors = [p.communicate(timeout=600)[1] for p in procs]
    assert [p.returncode for p in procs] == [0] * 8, errors
    found = runs(project)
    assert len(found) == 8 and {r.info.status for r in found} == {"FINISHED"}
    assert {r.data.params["robot.id"] for r in found} == {f"arm_{i}" for i in range(8)}


def test_a_tracking_server_that_is_down_fails_fast_naming_it(tmp_path):
    project = copy_project(tmp_path / "p")
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    uri = f"http://127.0.0.1:{port}"
    t0 = time.monotonic()
    out = robo("calibrate", "tracking=server", f"tracking.uri={uri}", cwd=project)
    assert time.monotonic() - t0 < 60
    assert out.returncode == 1 and len(out.stderr.strip().splitlines()) == 1
    assert uri in out.stderr and "tracking.required=false" in out.stderr
    assert not (project / "data" / "calibration").exists()  # failed before any work
    out = robo("calibrate", "tracking=server", f"tracking.uri={uri}", "tracking.required=false", cwd=project)
    assert out.returncode == 0, out.stderr
    assert "going on without tracking" in out.stderr and (project / "data" / "calibration" / "sim_arm_0.json").is_file()


def test_a_busy_store_is_retried(tmp_path):
    project = copy_project(tmp_path / "p")
    assert robo("calibrate", "robot.id=first", cwd=project).returncode == 0  # the store exists
    db = sqlite3.connect(project / ".robo" / "mlflow.db", timeout=0, isolation_level=None, check_same_thread=False)
    db.execute("BEGIN EXCLUSIVE")  # nobody else can read or write until it ends

    def release():
        time.sleep(8.0)  # longer than SQLite's own 5 s busy timeout: the retry must carry it
        db.execute("COMMIT")

    threading.Thread(target=release).start()
    out = robo("calibrate", "robot.id=second", cwd=project)
    assert out.returncode == 0, out.stderr
    assert {r.data.params["robot.id"] for r in runs(project)} == {"first", "second"}
