"""`record` (library level): datasets, refusal, resume, discarded takes, replay, Ctrl-C."""

from __future__ import annotations

import numpy as np
import pytest
from robo_testing import config as make_cfg
from robo_testing import run_stage

from robo.errors import RoboError


def calibrated(tmp_path, *over):
    cfg = make_cfg(tmp_path, *over)
    run_stage("calibrate", cfg)
    return cfg


def check_valid(cfg, root=None):
    from robo.dataset.validate import load_calibration, validate_dataset
    from robo.env import make_env
    from robo.robot.sim.robot import motor_specs

    env = make_env(cfg.env)
    specs = {s.name: (s.mid, s.ticks_per_unit) for s in motor_specs(env)}
    limits = load_calibration(f"{cfg.paths.calibration}/{cfg.robot.id}.json", specs)
    report = validate_dataset(root or cfg.paths.raw_dataset, calibration=limits)
    assert report["ok"], report["errors"][:3]
    return report


def test_record_refuses_an_uncalibrated_robot(tmp_path, quiet):

    cfg = make_cfg(tmp_path, "record.episodes=1")
    with pytest.raises(RoboError, match=r"not calibrated.*run `robo calibrate"):
        run_stage("record", cfg)
    assert not (tmp_path / "raw").exists()


def test_record_obstacle_then_resume(tmp_path, quiet):
    from robo.dataset.reader import LeRobotDataset

    cfg = calibrated(tmp_path, "env=obstacle", "record.episodes=4")
    out = run_stage("record", cfg)
    assert out["episodes"] == 4 and out["discarded_takes"] == 0 and not out["interrupted"]
    ds = LeRobotDataset(tmp_path / "raw")
    assert ds.num_episodes == 4 and len(ds) == out["frames"]
    assert ds.meta.tasks == ["move the hand to the goal"] and ds.meta.fps == 30
    metas = [ds.episode_metadata(e) for e in range(4)]
    assert sorted(m["expert_side"] for m in metas) == ["left", "left", "right", "right"]
    assert all(m["success"] and not m["collision"] and "goal" in m and "start" in m for m in metas)
    start, end = ds.episode_range(1)
    ts = np.array([ds[i]["timestamp"] for i in range(start, end)])
    np.testing.assert_allclose(ts, np.arange(end - start) / 30, atol=1e-6)  # sim time
    ds.close()
    check_valid(cfg)

    with pytest.raises(RoboError, match="record.resume=true"):
        run_stage("record", cfg)
    out = run_stage("record", make_cfg(tmp_path, "env=obstacle", "record.episodes=2", "record.resume=true"))
    assert out["episodes"] == 2 and out["total_episodes"] == 6
    ds = LeRobotDataset(tmp_path / "raw")
    seeds = [ds.episode_metadata(e)["seed"] for e in range(6)]
    assert len(set(seeds)) == 6
    ds.close()
    check_valid(cfg)


def test_failed_takes_are_discarded_and_re_recorded(tmp_path, quiet):

    # No clearance: the expert drives through the post every time.
    over = ["env=obstacle", "env.expert_clearance=0.0", "record.episodes=1", "record.max_attempts=2"]
    cfg = calibrated(tmp_path, *over)
    with pytest.raises(RoboError, match="2 takes of the scripted teleop failed"):
        run_stage("record", cfg)
    out = run_stage("record", make_cfg(tmp_path, *over, "record.discard_failed=false", "record.overwrite=true"))
    assert out["episodes"] == 1 and out["failed_kept"] == 1
    from robo.dataset.reader import DatasetMeta

    meta = DatasetMeta(tmp_path / "raw").episode_metadata(0)
    assert meta["success"] is False and meta["collision"] is True


def test_replay_reproduces_the_recorded_episodes(tmp_path, quiet):
    from robo.dataset.reader import DatasetMeta, load_columns

    cfg = calibrated(tmp_path, "env=obstacle", "record.episodes=2", "record.seed=7")
    run_stage("record", cfg)
    replay = make_cfg(tmp_path, "env=obstacle", "teleop=replay", f"teleop.dataset={tmp_path / 'raw'}",
                      f"paths.raw_dataset={tmp_path / 'replayed'}", "record.episodes=2")
    out = run_stage("record", replay)
    assert out["episodes"] == 2
    a = load_columns(DatasetMeta(tmp_path / "raw"), ["action", "observation.state"])
    b = load_columns(DatasetMeta(tmp_path / "replayed"), ["action", "observation.state"])
    assert np.array_equal(a["action"], b["action"])
    assert np.array_equal(a["observation.state"], b["observation.state"])
    meta = DatasetMeta(tmp_path / "replayed").episode_metadata(1)
    assert meta["replay_of"]["episode"] == 1 and meta["expert_side"] in ("left", "right")


def test_ctrl_c_keeps_the_finished_episodes(tmp_path, quiet, monkeypatch):
    from robo.teleop import scripted as teleop

    cfg = calibrated(tmp_path, "env=obstacle", "record.episodes=5")
    calls = {"n": 0}
    act = teleop.ScriptedTeleop.act

    def interrupted(self, obs):
        calls["n"] += 1
        if calls["n"] == 100:  # in the middle of the third episode (~44 frames each)
            raise KeyboardInterrupt
        return act(self, obs)

    monkeypatch.setattr(teleop.ScriptedTeleop, "act", interrupted)
    out = run_stage("record", cfg)
    assert out["interrupted"] and out["episodes"] == 2
    assert check_valid(cfg)["episodes"] == 2


def test_record_pick_place_with_both_cameras(tmp_path, quiet):
    from robo.dataset.reader import LeRobotDataset

    cfg = calibrated(tmp_path, "env=pick_place", "record.episodes=1", "env.image_size=64")
    out = run_stage("record", cfg)
    assert out["episodes"] == 1
    ds = LeRobotDataset(tmp_path / "raw")
    item = ds[len(ds) - 1]
    for cam in ("top", "wrist"):
        img = item[f"observation.images.{cam}"]
        assert img.shape == (64, 64, 3) and img.dtype == np.uint8 and img.std() > 5
    assert ds.episode_metadata(0)["success"] is True
    assert ds.meta.info["robot_type"] == "sim_so100"
    ds.close()
    check_valid(cfg)


def test_same_record_seed_same_dataset(tmp_path, quiet):
    from robo.dataset.reader import DatasetMeta, load_columns

    cols = []
    for name in ("a", "b"):
        cfg = calibrated(tmp_path, "env=obstacle", "record.episodes=2", "record.seed=3",
                         f"paths.raw_dataset={tmp_path / name}")
        run_stage("record", cfg)
        meta = DatasetMeta(tmp_path / name)
        cols.append((load_columns(meta, ["action", "observation.state", "timestamp"]),
                     [meta.episode_metadata(e) for e in range(2)]))
    (a, meta_a), (b, meta_b) = cols
    assert meta_a == meta_b
    assert all(np.array_equal(a[k], b[k]) for k in a)
