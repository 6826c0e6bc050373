"""Crash safety: SIGKILL of a writer process loses at most the episode in progress."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from robo.dataset import layout
from robo.dataset.reader import LeRobotDataset
from robo.dataset.validate import validate_dataset
from robo.dataset.writer import DatasetWriter

SCRIPT = textwrap.dedent("""
    import sys, time, numpy as np
    from robo.dataset.synthetic import features, frame
    from robo.dataset.writer import DatasetWriter
    root, saved, endless = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
    cams = ("top", "wrist")
    w = DatasetWriter.create(root, fps=30, features=features(cams, 32, 4), robot_type="t")
    rng = np.random.default_rng(0)
    for ep in range(saved + 1):
        i = 0
        while True:
            w.add_frame(frame(ep, i, rng, cams, 32, 4), task="reach")
            i += 1
            if ep < saved and i == 12:
                w.save_episode({"ep": ep})
                break
            if ep == saved and i == 5:
                print("MID-EPISODE", flush=True)
            if ep == saved and not endless and i == 12:
                w.save_episode({"ep": ep})
                print("SAVED", flush=True)
                time.sleep(60)
            time.sleep(0.002)
""")


def run_writer(root, saved: int, endless: bool, env=None):
    return subprocess.Popen([sys.executable, "-c", SCRIPT, str(root), str(saved), "1" if endless else "0"],
                            stdout=subprocess.PIPE, text=True, env={**os.environ, **(env or {})})


def test_sigkill_mid_episode(tmp_path):
    root = tmp_path / "ds"
    proc = run_writer(root, saved=2, endless=True)
    try:
        assert proc.stdout.readline().strip() == "MID-EPISODE"
        time.sleep(0.05)  # the encoder has frames of the unsaved episode in flight
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    report = validate_dataset(root)  # as left behind, without any repair
    assert report["ok"], report["errors"]
    assert report["episodes"] == 2 and report["frames"] == 24
    ds = LeRobotDataset(root)
    assert ds.episode_metadata(1) == {"ep": 1}
    # Resume appends after the saved episodes and cleans the staging files.
    w = DatasetWriter.open(root)
    assert not (root / layout.STAGING).exists()
    from robo.dataset.synthetic import frame
    rng = np.random.default_rng(5)
    for i in range(3):
        w.add_frame(frame(2, i, rng, ("top", "wrist"), 32, 4), task="reach")
    assert w.save_episode() == 2
    w.close()
    report = validate_dataset(root)
    assert report["ok"] and report["frames"] == 27


@pytest.mark.parametrize("step,kept", [("journal", 2), ("videos", 2), ("data", 2), ("episodes", 3)])
def test_sigkill_inside_save_is_repaired(tmp_path, step, kept):
    """A kill between the files of a save leaves the journal; open() rolls back or forward."""
    root = tmp_path / "ds"
    proc = run_writer(root, saved=2, endless=False, env={"ROBO_TEST_FAULTS": f"writer.{step}:2"})
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == -signal.SIGKILL and "SAVED" not in out
    assert (root / layout.JOURNAL).exists()
    report = validate_dataset(root)  # as left behind: the committed episodes validate
    assert report["ok"], report["errors"]
    assert report["episodes"] == min(kept, 3) and any("interrupted" in w["message"] for w in report["warnings"])
    assert len(LeRobotDataset(root)) == 12 * min(kept, 3)  # the reader sees committed episodes only
    w = DatasetWriter.open(root)  # repairs
    assert w.num_episodes == kept
    w.close()
    report = validate_dataset(root)
    assert report["ok"], report["errors"]
    assert report["episodes"] == kept and report["frames"] == 12 * kept


@pytest.mark.slow
def test_random_kills(tmp_path):
    """SIGKILL at random moments of a stream of short episodes: always valid, always resumable."""
    import random

    rnd = random.Random(7)
    script = SCRIPT.replace("if ep < saved and i == 12:", "if ep < saved and i == 6:")
    for it in range(6):
        root = tmp_path / f"ds{it}"
        proc = subprocess.Popen([sys.executable, "-c", script, str(root), "40", "1"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rnd.uniform(0.8, 2.5))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if not (root / layout.INFO).exists():
            continue
        report = validate_dataset(root)
        assert report["ok"], report["errors"]
        w = DatasetWriter.open(root)
        assert w.num_episodes == report["episodes"]
        w.close()
        assert validate_dataset(root)["ok"]


@pytest.mark.parametrize("step", ["videos", "data"])
def test_a_repair_sets_aside_instead_of_deleting(tmp_path, step):
    """The bytes of the interrupted episode go to quarantine/, which validate reports and can clear."""
    from robo.config import preset
    from robo.dataset.validate import validate

    root = tmp_path / "ds"
    proc = run_writer(root, saved=2, endless=False, env={"ROBO_TEST_FAULTS": f"writer.{step}:2"})
    proc.communicate(timeout=120)
    w = DatasetWriter.open(root)
    w.close()
    folders = list((root / layout.QUARANTINE).iterdir())
    assert len(folders) == 1
    repair = json.loads((folders[0] / "repair.json").read_text())
    assert repair["truncated"] and set(repair["truncated"]) <= set(repair["quarantined"])
    for rel in repair["quarantined"]:  # every original is there, whole
        assert (folders[0] / rel).stat().st_size > 0
    video = next(r for r in repair["quarantined"] if r.endswith(".mp4") and r.startswith("videos/"))
    from robo.dataset.video import probe

    assert probe(folders[0] / video)["frames"] > probe(root / video)["frames"]  # the cut frames are kept aside
    report = validate_dataset(root)
    assert report["ok"] and any(m["check"] == "quarantine" for m in report["warnings"])
    assert len(LeRobotDataset(root)) == 24  # readers ignore it
    cleared = validate(preset("validate", dataset=str(root), calibration=None, clear_quarantine=True))
    assert cleared["quarantine_cleared"] and not (root / layout.QUARANTINE).exists()


def test_a_failed_save_refuses_further_use_and_loses_nothing(tmp_path, monkeypatch):
    """A full disk in the middle of a save: a clear error, no reuse of the writer, the saved
    episodes intact, and the reopened dataset appends again."""
    import errno

    from robo.dataset.synthetic import features, frame
    from robo.errors import RoboError

    root = tmp_path / "ds"
    cams = ("top", "wrist")
    rng = np.random.default_rng(0)
    w = DatasetWriter.create(root, fps=30, features=features(cams, 32, 4), robot_type="t", video_codec="h264")
    for ep in range(2):
        for i in range(10):
            w.add_frame(frame(ep, i, rng, cams, 32, 4), task="reach")
        w.save_episode({"ep": ep})
    real = layout.write_parquet_atomic

    def full_disk(path, table):
        if "/data/" in str(path):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, table)

    monkeypatch.setattr(layout, "write_parquet_atomic", full_disk)
    for i in range(10):
        w.add_frame(frame(2, i, rng, cams, 32, 4), task="reach")
    with pytest.raises(RoboError, match=r"saving episode 2 failed.*No space left.*intact.*record.resume=true"):
        w.save_episode({"ep": 2})
    with pytest.raises(RoboError, match="cannot be used after"):
        w.add_frame(frame(2, 0, rng, cams, 32, 4), task="reach")
    w.close()
    monkeypatch.setattr(layout, "write_parquet_atomic", real)
    assert validate_dataset(root)["episodes"] == 2
    w = DatasetWriter.open(root)  # the repair
    assert w.num_episodes == 2
    for i in range(10):
        w.add_frame(frame(3, i, rng, cams, 32, 4), task="reach")
    assert w.save_episode({"ep": 3}) == 2
    w.close()
    report = validate_dataset(root)
    assert report["ok"], report["errors"]
    assert report["episodes"] == 3 and LeRobotDataset(root).episode_metadata(1) == {"ep": 1}
