"""Data safety: a replacement recorded beside the old dataset, a writer that cleans up after any
failure, locks that hold across threads, repairs that never collide, checks before repairs, no path
out of a dataset, and what killed processes leave cleaned up."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from robo_testing import config, copy_project, robo_cmd, run_stage, sigint_default

from robo import atomic
from robo.dataset import layout
from robo.dataset.reader import DatasetMeta
from robo.dataset.synthetic import features, frame
from robo.dataset.writer import DatasetWriter, Quarantine
from robo.errors import RoboError
from robo.lock import acquire, holder, release


def digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def project(tmp_path):
    """A project with a calibrated obstacle robot and a recorded 2-episode dataset."""
    root = copy_project(tmp_path / "p")
    base = ["env=obstacle", "record.video_codec=h264", "tracking.enabled=false"]
    for args in (["calibrate"], ["record", "record.episodes=2"]):
        out = subprocess.run(robo_cmd(*args, *base), cwd=root, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
    return root, base


ENDLESS = 1_000_000  # episodes a recording cannot finish before the test's signal, however loaded the machine


def test_an_interrupted_overwrite_keeps_the_old_dataset_and_a_finished_one_replaces_it(project):
    root, base = project
    raw = root / "data" / "raw"
    before = digest(raw)
    proc = subprocess.Popen(robo_cmd("record", *base, "record.overwrite=true", f"record.episodes={ENDLESS}"), cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=sigint_default)  # Ctrl-C means Ctrl-C even under a background job
    replacement = raw.with_name(f".raw.record-{proc.pid}")
    deadline = time.monotonic() + 300
    while not (replacement / "meta" / "episodes").exists() and time.monotonic() < deadline:
        time.sleep(0.2)  # its first episode saved, beside the old dataset
    assert digest(raw) == before
    proc.send_signal(signal.SIGINT)
    out = proc.communicate(timeout=120)[0]
    assert "kept as it was" in out, out
    assert digest(raw) == before and not replacement.exists()
    # a kill leaves its replacement: the next overwrite removes it, then swaps its own in
    proc = subprocess.Popen(robo_cmd("record", *base, "record.overwrite=true", f"record.episodes={ENDLESS}"), cwd=root,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    killed = raw.with_name(f".raw.record-{proc.pid}")
    while not (killed / "meta" / "episodes").exists() and time.monotonic() < deadline + 300:
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert killed.exists() and digest(raw) == before
    out = subprocess.run(robo_cmd("record", *base, "record.overwrite=true", "record.episodes=3"), cwd=root,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert not killed.exists() and DatasetMeta(raw).info["total_episodes"] == 3
    assert not list(raw.parent.glob(".raw.record-*"))


def test_a_refused_resume_changes_nothing(project):
    root, base = project
    raw = root / "data" / "raw"
    (raw / layout.STAGING).mkdir(exist_ok=True)
    (raw / layout.STAGING / "observation.images.top.mp4").write_bytes(b"an unsaved episode's video")
    before = digest(raw)
    out = subprocess.run(robo_cmd("record", *base, "record.resume=true", "env.fps=15"), cwd=root,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "recorded with other features or fps (30 fps)" in out.stderr, out.stderr
    assert digest(raw) == before and not (raw / layout.QUARANTINE).exists()  # no repair ran


def write_some(root: Path, episodes: int = 1, codec: str = "h264") -> DatasetWriter:
    rng = np.random.default_rng(0)
    w = DatasetWriter.create(root, fps=30, features=features(("top",), 32, 4), robot_type="t", video_codec=codec)
    for ep in range(episodes):
        for i in range(6):
            w.add_frame(frame(ep, i, rng, ("top",), 32, 4), task="reach")
        w.save_episode({"ep": ep})
    return w


def test_close_after_an_encoder_failure_still_stops_it_removes_staging_and_releases_the_lock(tmp_path, monkeypatch):
    import errno

    from robo.dataset import video

    w = write_some(tmp_path / "ds")

    def full_disk(self, image):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(video.EpisodeEncoder, "encode", full_disk)
    rng = np.random.default_rng(1)
    for i in range(3):
        try:
            w.add_frame(frame(1, i, rng, ("top",), 32, 4), task="reach")
        except RoboError as err:  # add_frame may see the failure first
            assert "No space left on device" in str(err)
            break
        time.sleep(0.2)  # the encoder thread fails on the first frame
    with pytest.raises(RoboError, match="No space left on device"):  # and close still reports it, after cleaning up
        w.close()
    assert not w._encoder.is_alive() and not (tmp_path / "ds" / layout.STAGING).exists()
    assert holder(tmp_path / "ds") is None  # the lock went
    monkeypatch.undo()
    again = DatasetWriter.open(tmp_path / "ds")
    assert again.num_episodes == 1
    again.close()


def test_record_keeps_the_first_error_and_still_releases_the_robot(tmp_path, monkeypatch):
    from robo.robot.sim.robot import SimRobot

    cfg = config(tmp_path, "env=obstacle", "record.episodes=2", "record.video_codec=h264")
    run_stage("calibrate", cfg)
    disconnected = []
    real = SimRobot.disconnect
    monkeypatch.setattr(SimRobot, "disconnect", lambda self: (disconnected.append(1), real(self))[1])
    monkeypatch.setattr(DatasetWriter, "save_episode", lambda self, meta=None: (_ for _ in ()).throw(
        RoboError("disk full while saving")))
    real_close = DatasetWriter.close

    def close_then_fail(self):  # close does its cleanup, then reports a failure of its own
        real_close(self)
        raise RuntimeError("close failed too")

    monkeypatch.setattr(DatasetWriter, "close", close_then_fail)
    with pytest.raises(RoboError, match="disk full while saving"):
        run_stage("record", cfg)
    assert disconnected
    assert holder(tmp_path / "raw") is None


def test_a_writer_that_fails_to_build_releases_its_lock(tmp_path, monkeypatch):
    monkeypatch.setattr(DatasetWriter, "_load_file_state", lambda self: (_ for _ in ()).throw(OSError("unreadable")))
    with pytest.raises(OSError, match="unreadable"):
        write_some(tmp_path / "ds", episodes=0)
    assert holder(tmp_path / "ds") is None
    monkeypatch.undo()
    shutil.rmtree(tmp_path / "ds")
    write_some(tmp_path / "ds").close()


def test_another_thread_of_the_process_is_refused_the_lock(tmp_path):
    path = acquire(tmp_path / "ds")
    try:
        errors = []

        def other():
            try:
                acquire(tmp_path / "ds")
            except RoboError as exc:
                errors.append(str(exc))

        thread = threading.Thread(target=other)
        thread.start()
        thread.join()
        assert len(errors) == 1 and "another thread of this process" in errors[0], errors
        assert acquire(tmp_path / "ds") == path  # the holding thread re-enters
        release(path)
    finally:
        release(path)
    assert holder(tmp_path / "ds") is None


def test_two_repairs_in_one_second_get_their_own_quarantine_folders(tmp_path):
    root = tmp_path / "ds"
    root.mkdir()
    folders = {Quarantine(root).folder for _ in range(2)}
    for q in [Quarantine(root), Quarantine(root)]:
        q.folder.mkdir(parents=True)
        folders.add(q.folder)
    assert len(folders) == 4


def test_clearing_the_quarantine_takes_the_writer_lock(dataset, tmp_path):
    from robo.dataset.validate import validate

    (dataset / layout.QUARANTINE / "x").mkdir(parents=True)
    (dataset / layout.QUARANTINE / "x" / "repair.json").write_text("{}")
    options = config(tmp_path, f"validate.dataset={dataset}", "validate.calibration=null",
                     "validate.clear_quarantine=true").validate
    holder_proc = subprocess.Popen([sys.executable, "-c", "import sys, time; from robo.lock import acquire; "
                                    f"acquire({str(dataset)!r}); print('held', flush=True); time.sleep(60)"],
                                   stdout=subprocess.PIPE, text=True)
    try:
        assert holder_proc.stdout.readline().strip() == "held"
        with pytest.raises(RoboError, match="is being written by pid"):
            validate(options)
        assert (dataset / layout.QUARANTINE).exists()
    finally:
        holder_proc.kill()
        holder_proc.wait()
    assert validate(options)["quarantine_cleared"] and not (dataset / layout.QUARANTINE).exists()


@pytest.mark.parametrize("key", ["observation.images/../../escape", "..", ".hidden", "observation.images.a/b"])
def test_a_video_key_that_could_name_a_path_is_refused(dataset, key):
    info = json.loads((dataset / layout.INFO).read_text())
    info["features"][key] = info["features"].pop("observation.images.top")
    (dataset / layout.INFO).write_text(json.dumps(info))
    with pytest.raises(RoboError, match="cannot name a folder") as err:
        DatasetMeta(dataset)
    assert repr(key) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(RoboError, match="cannot name a folder"):
        DatasetWriter.open(dataset)
    with pytest.raises(RoboError, match="cannot name a folder"):
        DatasetWriter.create(dataset.with_name("new"), fps=30, features={key: {"dtype": "video", "shape": [8, 8, 3]}})
    assert holder(dataset.with_name("new")) is None


def test_killed_processes_folders_are_cleaned_at_the_next_start_and_live_ones_stay(tmp_path):
    dead = subprocess.Popen(["true"])
    dead.wait()
    dst = tmp_path / "eval"
    stale, live = dst.with_name(f".eval.tmp-{dead.pid}"), dst.with_name(f".eval.tmp-{os.getppid()}")
    for folder in (stale, live):
        (folder / "rollouts").mkdir(parents=True)
    stale.with_name(f".{stale.name}.lock").write_text("{}")
    assert atomic.clean_siblings(dst, "tmp") == [stale]
    assert not stale.exists() and not stale.with_name(f".{stale.name}.lock").exists() and live.exists()


def test_a_swap_cut_short_is_put_back_when_the_dataset_is_opened(dataset):
    before = digest(dataset)
    os.replace(dataset, dataset.with_name(f".{dataset.name}.old"))  # a crash between replace_dir's two renames
    assert DatasetMeta(dataset).info["total_episodes"] == 3 and digest(dataset) == before
    os.replace(dataset, dataset.with_name(f".{dataset.name}.old"))
    fresh = dataset.with_name("fresh")
    shutil.copytree(dataset.with_name(f".{dataset.name}.old"), fresh)
    atomic.replace_dir(fresh, dataset)  # the next swap restores first, never deletes the only copy
    assert digest(dataset) == before and not dataset.with_name(f".{dataset.name}.old").exists()
