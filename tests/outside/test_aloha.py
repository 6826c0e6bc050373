"""env=aloha_transfer_cube on gym-aloha's own task (runs in .venv-aloha: MuJoCo 3.8.1, dm-control,
gym-aloha; the core run, on MuJoCo 4 without them, skips this module)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("gym_aloha")

from omegaconf import OmegaConf
from robo_testing import ROOT, copy_project
from robo_testing import robo as run_robo

OFF = "tracking.enabled=false"
ENV = ["env=aloha_transfer_cube", "robot=direct"]


def make(**over):
    from robo.env import make_env

    cfg = OmegaConf.load(ROOT / "conf/env/aloha_transfer_cube.yaml")
    for k, v in over.items():
        cfg[k] = v
    return make_env(cfg)


def run_expert(env, seed: int):
    """One expert episode; per step the adapter's success and gym-aloha's own reward."""
    obs, info = env.reset(seed=seed)
    expert = env.expert()
    expert.reset(obs, info, np.random.default_rng(seed))
    steps = []
    while True:
        obs, reward, terminated, truncated, info = env.step(expert.act(obs))
        steps.append((info["is_success"], env._task.get_reward(env.physics), reward))
        if terminated or truncated:
            return info, steps, obs


def test_the_expert_transfers_the_cube_and_success_is_the_benchmarks_reward():
    env = make(cameras=[])
    try:
        for seed in (0, 7, 123):
            info, steps, _ = run_expert(env, seed)
            assert info["is_success"], (seed, env.failure_mode())
            # success is gym-aloha's reward 4 (left gripper holds the cube off the table), from its first step
            first = next(i for i, s in enumerate(steps) if s[1] == 4)
            assert [s[0] for s in steps] == [i >= first for i in range(len(steps))]
            assert all(r == g for _, g, r in steps)
            assert len(steps) == first + 1 < env.max_steps  # the episode ends on success
    finally:
        env.close()


def test_a_seed_places_the_cube_where_gym_alohas_own_sampling_does():
    from gym_aloha.utils import sample_box_pose

    env = make(cameras=[])
    try:
        for seed in (0, 5):
            env.reset(seed=seed)
            box = env.physics.data.qpos[16:19]
            assert np.allclose(box, sample_box_pose(seed)[:3])
            first, again = env.reset(seed=seed)[0], env.reset(seed=seed)[0]
            assert np.allclose(first["observation.state"], again["observation.state"])
        env.reset(seed=1)
        assert not np.allclose(env.physics.data.qpos[16:19], sample_box_pose(0)[:3])
    finally:
        env.close()


def test_a_failed_episode_is_classified_by_the_stage_it_reached():
    env = make(cameras=[])
    try:
        env.reset(seed=3)
        hold = env.hold_action()
        for _ in range(env.max_steps):  # holding still: the cube is never touched
            _, _, terminated, truncated, info = env.step(hold)
            if terminated or truncated:
                break
        assert truncated and not info["is_success"] and env.failure_mode() == "missed_grasp"
    finally:
        env.close()


def test_cameras_render_at_the_configured_size_with_cheap_settings():
    env = make(cameras=["top", "left_wrist"], image_size=48, image_width=64)
    try:
        obs, _ = env.reset(seed=0)
        top, wrist = obs["observation.images.top"], obs["observation.images.left_wrist"]
        assert top.shape == wrist.shape == (48, 64, 3) and top.dtype == np.uint8
        assert top.std() > 10 and not np.array_equal(top, wrist)
        assert env.model.vis.quality.shadowsize == 0 and env.model.vis.quality.offsamples == 0
        assert env.features["observation.images.top"]["shape"] == [48, 64, 3]
        # the arms move: a later frame differs
        hold = env.hold_action()
        hold[1] += 0.3
        for _ in range(20):
            obs, *_ = env.step(hold)
        assert np.abs(obs["observation.images.top"].astype(int) - top.astype(int)).mean() > 0.5
    finally:
        env.close()


def test_cli_records_a_valid_dataset_trains_and_evaluates(tmp_path):
    """record → validate → train → eval through the real CLI (robot=direct needs no calibration;
    the recorder's own stats let training read the raw dataset)."""
    proj = copy_project(tmp_path / "proj")
    small = ["env.image_size=24", "env.image_width=32", "paths.dataset=${paths.raw_dataset}"]
    r = run_robo("record", *ENV, *small, "record.episodes=2", OFF, cwd=proj)
    assert r.returncode == 0, r.stderr
    info = json.loads((proj / "data/raw/meta/info.json").read_text())
    assert info["fps"] == 50 and info["robot_type"] == "aloha" and info["total_episodes"] == 2
    assert info["features"]["action"]["names"][6] == "left_arm_gripper"
    assert info["features"]["observation.images.top"]["shape"] == [24, 32, 3]
    r = run_robo("validate", *ENV, *small, "validate.calibration=null", OFF, cwd=proj)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run_robo("train", *ENV, *small, "policy=act", "train.steps=2", "train.batch_size=4", "train.save_every=2",
                 "train.warmup_steps=1", OFF, cwd=proj)
    assert r.returncode == 0, r.stderr
    r = run_robo("eval", *ENV, *small, "policy=act", "eval.episodes=1", "eval.workers=1", "eval.videos=0",
                 "env.episode_seconds=0.4", OFF, cwd=proj)
    assert r.returncode == 0, r.stderr
    metrics = json.loads((proj / "reports/eval/act/metrics.json").read_text())
    assert metrics["episodes"] == 1 and metrics["success_rate"] == 0.0
    assert metrics["failure_modes"] == {"missed_grasp": 1.0}


def test_robot_sim_on_aloha_is_a_one_line_error(tmp_path):
    from robo_testing import config as make_cfg

    from robo.env import make_env
    from robo.errors import RoboError
    from robo.robot import make_robot

    cfg = make_cfg(tmp_path, "env=aloha_transfer_cube", "env.cameras=[]")
    env = make_env(cfg.env)
    try:
        with pytest.raises(RoboError, match=r"^env=aloha_transfer_cube is commanded in its own action space.*"
                                            r"add robot=direct$"):
            make_robot(cfg.robot, env, str(tmp_path / "cal"))
    finally:
        env.close()
