"""tracking=server against a real `mlflow server` (SQLite backend, served artifact folder)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.request

import pytest
from robo_testing import copy_project, robo_cmd

from robo.eval.metrics import summarize


@pytest.fixture
def server(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    uri = f"http://127.0.0.1:{port}"
    proc = subprocess.Popen([sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
                             "--backend-store-uri", f"sqlite:///{tmp_path / 'server.db'}",
                             "--artifacts-destination", str(tmp_path / "server-artifacts"), "--workers", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while True:
        try:
            with urllib.request.urlopen(uri + "/health", timeout=2) as resp:
                if resp.status == 200:
                    break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"mlflow server did not start: {proc.stderr.read()[-2000:]}")
        time.sleep(0.5)
    yield uri
    proc.terminate()
    proc.wait(timeout=30)


def test_stages_log_to_a_shared_tracking_server(server, tmp_path):
    from mlflow.tracking import MlflowClient

    project = copy_project(tmp_path / "p")
    for policy, wins in [("bc", 3), ("flow", 8)]:  # evaluations for the report stage to compare
        eps = [{"success": i < wins, "collision": i >= wins, "return": 0.0, "length": 40,
                "chunk_latency_ms": [5.0]} for i in range(10)]
        folder = project / "reports" / "eval" / policy
        folder.mkdir(parents=True)
        (folder / "metrics.json").write_text(json.dumps({**summarize(eps), "policy": policy}))
    on_server = ["tracking=server", f"tracking.uri={server}"]
    # two stages at once, and a third: all against the one server
    jobs = [robo_cmd("report", *on_server, "pipeline.policies=[bc,flow]"),
            robo_cmd("calibrate", *on_server, "robot.id=arm_a"), robo_cmd("calibrate", *on_server, "robot.id=arm_b")]
    procs = [subprocess.Popen(cmd, cwd=project, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for cmd in jobs]
    errors = [p.communicate(timeout=600)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], errors
    assert not (project / ".robo" / "mlflow.db").exists()  # nothing went to the embedded store

    client = MlflowClient(server)
    runs = client.search_runs([client.get_experiment_by_name("robo").experiment_id])
    assert sorted(r.data.tags["robo.stage"] for r in runs) == ["calibrate", "calibrate", "report"]
    assert {r.info.status for r in runs} == {"FINISHED"}
    assert {r.data.params.get("robot.id") for r in runs if r.data.tags["robo.stage"] == "calibrate"} == {
        "arm_a", "arm_b"}
    report = next(r for r in runs if r.data.tags["robo.stage"] == "report")
    assert report.data.params["pipeline.policies"] == "['bc', 'flow']"
    assert {k: v for k, v in report.data.metrics.items() if k != "wall_s"} == {"bc.success_rate": 0.3,
                                                                               "flow.success_rate": 0.8}
    names = {a.path for a in client.list_artifacts(report.info.run_id, "report")}
    assert "report/report.md" in names and "report/success.png" in names
    local = client.download_artifacts(report.info.run_id, "report/report.md", str(tmp_path / "download"))
    assert "| flow | 80% |" in open(local).read()  # served back through the server, byte for byte
