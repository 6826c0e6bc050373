"""Multirun: a Hydra sweep runs each job as its own robo process, grouped in MLflow."""

from __future__ import annotations

import json
import re
from pathlib import Path

from robo_testing import robo


def fake_evals(project: Path) -> None:
    for i, policy in enumerate(["bc", "act", "diffusion", "flow", "vla"]):
        d = project / "reports" / "eval" / policy
        d.mkdir(parents=True)
        rate = 0.2 * (i + 1)
        (d / "metrics.json").write_text(json.dumps({
            "policy": policy, "episodes": 10, "success_rate": rate, "success_ci_low": rate - 0.1,
            "success_ci_high": rate + 0.1, "collision_rate": 1 - rate, "mean_return": rate,
            "mean_length": 100.0, "latency_ms_p50": 5.0, "latency_ms_p95": 7.0,
        }))


def test_multirun_runs_one_process_per_job_and_groups_runs(project: Path) -> None:
    from mlflow.tracking import MlflowClient

    fake_evals(project)
    out = robo("report", "-m", "paths.report=out/a,out/b,out/c", cwd=project)
    assert out.returncode == 0, out.stderr
    pids = re.findall(r"job pid (\d+): robo report (\S+)", out.stderr)
    assert len(pids) == 3 and len({p for p, _ in pids}) == 3
    assert sorted(o for _, o in pids) == ["paths.report=out/a", "paths.report=out/b", "paths.report=out/c"]
    for name in "abc":
        assert "| flow | 80% |" in (project / "out" / name / "report.md").read_text()
    client = MlflowClient(f"sqlite:///{project / '.robo' / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("robo").experiment_id])
    groups = {r.data.tags.get("robo.group") for r in runs}
    assert len(runs) == 3 and len(groups) == 1 and groups.pop().startswith("sweep-report-")


def test_multirun_rejects_a_bad_job_before_running_any(project: Path) -> None:
    fake_evals(project)
    out = robo("report", "-m", "paths.report=out/a,out/b", "pipeline.polices=[bc]", "tracking=off", cwd=project)
    assert out.returncode != 0
    assert "pipeline.policies" in out.stderr
    assert "job pid" not in out.stderr and not (project / "out").exists()


def test_failing_job_fails_the_sweep(project: Path) -> None:
    out = robo("report", "-m", "paths.report=out/a,out/b", "tracking=off", cwd=project)  # no evals
    assert out.returncode != 0


def test_sweep_jobs_get_their_own_outputs(project: Path) -> None:
    fake_evals(project)
    out = robo("report", "-m", "pipeline.policies=[bc],[flow]", "tracking=off", cwd=project)
    assert out.returncode == 0, out.stderr
    first = (project / "reports" / "report@pipeline.policies=[bc],tracking=off" / "report.md").read_text()
    second = (project / "reports" / "report@pipeline.policies=[flow],tracking=off" / "report.md").read_text()
    assert "| bc |" in first and "| flow |" not in first
    assert "| flow |" in second and "| bc |" not in second


def test_sweep_outputs_come_from_the_params_file(project: Path, tmp_path: Path) -> None:
    """With --params the jobs' own outputs derive from that file's paths, not from conf/."""
    import yaml

    data = yaml.safe_load((project / "params.yaml").read_text())
    data["paths"]["evaluations"] = "other/eval"
    data["paths"]["report"] = "other/report"
    params = project / "other.yaml"
    params.write_text(yaml.safe_dump(data))
    for _i, policy in enumerate(["bc", "flow"]):
        d = project / "other" / "eval" / policy
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps({
            "policy": policy, "episodes": 10, "success_rate": 0.5, "success_ci_low": 0.2, "success_ci_high": 0.8,
            "collision_rate": 0.5, "mean_return": 0.5, "mean_length": 100.0, "latency_ms_p50": 5.0}))
    out = robo("report", "-m", "report.title=A,B", "pipeline.policies=[bc,flow]", "tracking.enabled=false",
               "--params", str(params), cwd=project)
    assert out.returncode == 0, out.stderr
    made = sorted(p.parent.name for p in (project / "other").glob("report@*/report.md"))
    assert len(made) == 2 and all("report.title=" in m for m in made), made
    assert not (project / "reports").exists()  # nothing where conf/'s paths point
