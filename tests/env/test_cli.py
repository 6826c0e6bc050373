"""The real CLI: calibrate → record → validate, the refusal message, and SIGKILL mid-record."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest
from robo_testing import ROOT, copy_project, robo_cmd, sigint_default
from robo_testing import robo as run_robo

OFF = "tracking.enabled=false"


@pytest.fixture
def proj(tmp_path):
    return copy_project(tmp_path / "proj")


def test_calibrate_record_validate(proj):
    r = run_robo("record", "env=obstacle", "record.episodes=5", OFF, cwd=proj)
    assert r.returncode == 1
    assert "not calibrated" in r.stderr and "run `robo calibrate" in r.stderr
    assert "Traceback" not in r.stderr
    r = run_robo("calibrate", OFF, cwd=proj)
    assert r.returncode == 0, r.stderr
    assert (proj / "data/calibration/sim_arm_0.json").is_file()
    r = run_robo("record", "env=obstacle", "record.episodes=5", OFF, cwd=proj)
    assert r.returncode == 0, r.stderr
    assert "frames_per_s" in r.stdout
    r = run_robo("validate", "validate.calibration=data/calibration/sim_arm_0.json", OFF, cwd=proj)
    assert r.returncode == 0, r.stdout + r.stderr


def test_calibrate_reports_a_stuck_joint(proj):
    r = run_robo("calibrate", "robot.stuck_motors=[elbow]", OFF, cwd=proj)
    assert r.returncode == 1
    assert "'elbow'" in r.stderr and "stuck" in r.stderr and "Traceback" not in r.stderr


def test_sigkill_mid_record_keeps_the_saved_episodes(proj):
    from robo.dataset import meta as mt

    assert run_robo("calibrate", OFF, cwd=proj).returncode == 0
    env = {k: v for k, v in os.environ.items() if k != "ROBO_PROJECT"}
    env["PYTHONPATH"] = str(ROOT)
    # Real-time pacing: ~1.5 s per episode, so the kill lands in the middle of one.
    proc = subprocess.Popen(robo_cmd("record", "env=obstacle", "record.episodes=40",
                                     "record.realtime=true", OFF, "-q"),
                            cwd=proj, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    root = proj / "data/raw"
    saved, deadline = 0, time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            try:
                saved = len(mt.read_episodes(root)) if (root / "meta/info.json").exists() else 0
            except Exception:  # noqa: BLE001 - reading while a save is being committed
                saved = 0
            if saved >= 2:
                time.sleep(0.7)  # into the next episode
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert saved >= 2
    r = run_robo("validate", "validate.calibration=data/calibration/sim_arm_0.json", OFF, cwd=proj)
    assert r.returncode == 0, r.stdout + r.stderr
    kept = len(mt.read_episodes(root))
    assert kept >= saved
    r = run_robo("record", "env=obstacle", "record.episodes=1", "record.resume=true", OFF, cwd=proj)
    assert r.returncode == 0, r.stderr
    assert len(mt.read_episodes(root)) == kept + 1


def test_ctrl_c_saves_finished_episodes_and_exits_cleanly(proj):
    from robo.dataset import meta as mt

    assert run_robo("calibrate", OFF, cwd=proj).returncode == 0
    env = {k: v for k, v in os.environ.items() if k != "ROBO_PROJECT"}
    env["PYTHONPATH"] = str(ROOT)
    proc = subprocess.Popen(robo_cmd("record", "env=obstacle", "record.episodes=40",
                                     "record.realtime=true", OFF),
                            cwd=proj, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)
    root = proj / "data/raw"
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            try:
                if (root / "meta/info.json").exists() and len(mt.read_episodes(root)) >= 1:
                    break
            except Exception:  # noqa: BLE001 - reading while a save is being committed
                pass
            time.sleep(0.2)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "interrupted" in err and "Traceback" not in err
    kept = len(mt.read_episodes(root))
    assert 1 <= kept < 40
    from robo.dataset import layout

    assert not (root / layout.STAGING).exists()  # the writer closed and cleaned up
    r = run_robo("validate", OFF, cwd=proj)
    assert r.returncode == 0, r.stdout + r.stderr
