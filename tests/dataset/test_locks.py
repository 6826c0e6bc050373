"""One writer per dataset and checkpoint: a second writer refuses at once naming the first, a
killed holder's lock is released by the OS, readers never wait."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from robo_testing import copy_project, robo, robo_cmd

from robo.errors import RoboError
from robo.lock import holder, lock_path, writer_lock

OFF = "tracking.enabled=false"


def wait_for_lock(folder: Path, pid: int, timeout: float = 60) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        info = holder(folder)
        if info and info.get("pid") == pid:
            return info
        time.sleep(0.05)
    raise AssertionError(f"pid {pid} never took the lock of {folder}")


@pytest.fixture
def recorded(tmp_path):
    project = copy_project(tmp_path / "p")
    assert robo("calibrate", OFF, cwd=project).returncode == 0
    out = robo("record", "record.episodes=2", OFF, cwd=project)
    assert out.returncode == 0, out.stderr
    return project


def test_two_recorders_on_one_dataset_the_second_refuses(recorded):
    # paced to the wall clock: ~1.5 s an episode, so it is still writing when the second starts
    first = subprocess.Popen(robo_cmd("record", "record.resume=true", "record.episodes=6", "record.realtime=true", OFF),
                             cwd=recorded,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        info = wait_for_lock(recorded / "data" / "raw", first.pid)
        assert info["command"] == "robo record"
        second = robo("record", "record.resume=true", "record.episodes=3", OFF, cwd=recorded)
        assert second.returncode == 1
        line = second.stderr.strip()
        assert len(line.splitlines()) == 1 and f"is being written by pid {first.pid} (robo record), started" in line
        assert "dataset data/raw" in line
    finally:
        _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    check = robo("validate", "validate.calibration=null", OFF, cwd=recorded)
    assert check.returncode == 0, check.stdout + check.stderr
    from robo.dataset.reader import DatasetMeta

    assert DatasetMeta(recorded / "data" / "raw").total_episodes == 8  # none lost, none twice


def test_a_killed_recorders_lock_is_taken_over(recorded):
    first = subprocess.Popen(robo_cmd("record", "record.resume=true", "record.episodes=50", OFF), cwd=recorded,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for_lock(recorded / "data" / "raw", first.pid)
    time.sleep(1.0)
    first.send_signal(signal.SIGKILL)
    first.wait()
    assert holder(recorded / "data" / "raw") is None  # the OS released it with the process
    assert json.loads(lock_path(recorded / "data" / "raw").read_text())["pid"] == first.pid  # stale text only
    after = robo("record", "record.resume=true", "record.episodes=1", OFF, cwd=recorded)
    assert after.returncode == 0, after.stderr
    assert robo("validate", "validate.calibration=null", OFF, cwd=recorded).returncode == 0


def test_two_trainings_into_one_checkpoint_the_second_refuses(tmp_path):
    from robo.dataset.synthetic import make_dataset

    project = copy_project(tmp_path / "p")
    make_dataset(project / "data" / "dataset", episodes=2, frames=30, cameras=(), dim=4, action_dim=2, codec="h264",
                 motion="bimodal")
    small = ["policy=bc", "policy.hidden_dims=[16]", "train.batch_size=4", "train.threads=1", OFF]
    first = subprocess.Popen(robo_cmd("train", *small, "train.steps=100000", "train.save_every=100000"), cwd=project,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_lock(project / "data" / "checkpoints" / "bc", first.pid)
        second = robo("train", *small, "train.steps=4", cwd=project)
        assert second.returncode == 1
        assert f"checkpoint data/checkpoints/bc is being written by pid {first.pid} (robo train)" in second.stderr
    finally:
        first.kill()
        first.wait()
    again = robo("train", *small, "train.steps=4", cwd=project)  # the lock died with its holder
    assert again.returncode == 0, again.stderr


def test_the_lock_is_reentrant_in_a_process_and_exclusive_across(tmp_path):
    folder = tmp_path / "ds"
    with writer_lock(folder), writer_lock(folder):  # a stage and the writer it opens
        other = subprocess.run(["python3", "-c", (
            "import fcntl, sys; f = open(sys.argv[1], 'a');\n"
            "try:\n fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB); print('got')\n"
            "except BlockingIOError: print('busy')"), str(lock_path(folder))], capture_output=True, text=True)
        assert other.stdout.strip() == "busy"
    assert holder(folder) is None
    with pytest.raises(RoboError, match="is being written by pid"):
        proc = subprocess.Popen(["python3", "-c", (
            "import fcntl, sys, time; f = open(sys.argv[1], 'a'); fcntl.flock(f, fcntl.LOCK_EX); "
            "print('held', flush=True); time.sleep(30)"), str(lock_path(folder))], stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == "held"
            with writer_lock(folder):
                pass
        finally:
            proc.kill()
            proc.wait()
