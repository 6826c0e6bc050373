"""Sweeps through hydra-submitit-launcher: real submitit jobs locally, the SLURM preset up to sbatch."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import hydra_plugins.hydra_submitit_launcher  # noqa: F401 - `setup.sh dev` installs it: fail loudly if not
from robo_testing import robo


def the_sweep_dir(project: Path) -> Path:
    sweeps = list((project / ".robo" / "sweeps").iterdir())
    assert len(sweeps) == 1, sweeps
    return sweeps[0].resolve()  # as robo names it


def test_submitit_local_sweep_runs_real_jobs_with_separate_outputs_and_one_group(project: Path) -> None:
    from mlflow.tracking import MlflowClient

    out = robo("calibrate", "-m", "robot.id=arm_a,arm_b", "hydra/launcher=submitit_local", cwd=project)
    assert out.returncode == 0, out.stderr
    sweep = the_sweep_dir(project)
    # submitit's own job folders, one per job, inside the sweep's folder, each with its logs
    folders = [f for f in (sweep / ".submitit").iterdir() if f.name.isdigit()]
    assert len(folders) == 2, folders
    echoed = [(f / f"{f.name}_0_log.err").read_text() for f in folders]
    ran = sorted(rid for text in echoed for rid in re.findall(r"robo calibrate robot\.id=(\w+) ", text))
    assert ran == ["arm_a", "arm_b"], echoed  # one job each (the order of their pids is not theirs)
    assert all((f / f"{f.name}_0_log.out").is_file() for f in folders)
    pids = {re.search(r"job pid (\d+)", text).group(1) for text in echoed}
    assert len(pids) == 2  # one robo process per job
    # each job wrote its own calibration, beside the usual path, and its own log
    for n, robot in enumerate(["arm_a", "arm_b"]):
        doc = json.loads((project / "data" / f"calibration@robot.id={robot}" / f"{robot}.json").read_text())
        assert doc
        status = json.loads((sweep / f"job-{n:04d}.json").read_text())
        assert status["job"] == [f"robot.id={robot}"] and status["exit_code"] == 0
        assert f"calibration@robot.id={robot}/{robot}.json" in Path(status["log"]).read_text()
    assert not (project / "data" / "calibration").exists()
    client = MlflowClient(f"sqlite:///{project / '.robo' / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("robo").experiment_id])
    groups = {r.data.tags.get("robo.group") for r in runs}
    assert len(runs) == 2 and len(groups) == 1, groups
    assert groups.pop() == f"sweep-calibrate-{sweep.name}"


def test_a_failing_submitit_job_fails_the_sweep_naming_its_log(project: Path) -> None:
    # a stuck motor passes validation and fails at run time, in that job only
    out = robo("calibrate", "-m", "robot.stuck_motors=[],[elbow]", "hydra/launcher=submitit_local",
               "tracking=off", cwd=project)
    assert out.returncode == 1
    errors = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, out.stderr
    sweep = the_sweep_dir(project)
    m = re.fullmatch(r"error: sweep sweep-calibrate-\S+: 1 of 2 job\(s\) failed "
                     r"\(robot\.stuck_motors=\[elbow\] tracking=off: log (\S+), submitit log (\S+)\)", errors[0])
    assert m, errors[0]
    log, submitit_log = (project / m.group(1)).resolve(), (project / m.group(2)).resolve()  # relative to where robo ran
    assert log == sweep / "job-0001.log"
    assert submitit_log.parent.parent == sweep / ".submitit"
    for text in (log.read_text(), submitit_log.read_text()):
        assert "error: calibrating sim_arm_0: motor 'elbow' (id 2) moved only 0 ticks" in text
    assert "error" not in (sweep / "job-0000.log").read_text()  # the other job ran, and fine
    assert (project / "data" / "calibration@robot.stuck_motors=[],tracking=off" / "sim_arm_0.json").is_file()


def test_slurm_preset_reaches_sbatch_with_its_keys_and_job_folders_in_the_sweep(project: Path,
                                                                                tmp_path: Path) -> None:
    """No cluster here: a fake `srun` (submitit looks for it) and a fake `sbatch` that keeps the
    script the real plugin and submitit wrote, then refuses it."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "srun").write_text("#!/bin/sh\nexit 1\n")
    (bin_dir / "sbatch").write_text('#!/bin/sh\ncp "$1" "$SBATCH_COPY"\necho "sbatch: no cluster" >&2\nexit 1\n')
    for tool in bin_dir.iterdir():
        tool.chmod(0o755)
    script = tmp_path / "sbatch.sh"
    env = {"PATH": f"{bin_dir}:{os.environ['PATH']}", "SBATCH_COPY": str(script)}
    out = robo("calibrate", "-m", "robot.id=arm_a,arm_b", "hydra/launcher=slurm", "hydra.launcher.partition=gpu",
               "hydra.launcher.timeout_min=30", "hydra.launcher.account=lab", "tracking=off", cwd=project, env=env)
    assert out.returncode != 0 and "sbatch: no cluster" in out.stderr
    sweep = the_sweep_dir(project)
    lines = set(script.read_text().splitlines())
    assert {"#SBATCH --partition=gpu", "#SBATCH --time=30", "#SBATCH --account=lab",  # overridden
            "#SBATCH --gpus-per-node=1", "#SBATCH --cpus-per-task=8", "#SBATCH --mem=32GB",  # the preset's
            "#SBATCH --ntasks-per-node=1", "#SBATCH --job-name=robo-calibrate", "#SBATCH --array=0-1%2",
            f"#SBATCH --output={sweep}/.submitit/%A_%a/%A_%a_0_log.out"} <= lines, lines
    assert not list(sweep.glob("job-*")) and not (project / "data").exists()  # nothing ran
