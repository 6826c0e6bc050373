"""The tasks: expert success, the obstacle's two modes, determinism, gym API, rendering."""

from __future__ import annotations

import numpy as np
import pytest
from robo_testing import preset

from robo.env import make_env


def rollout(env, seed: int, expert=None, plan=None):
    """One episode; returns (states, actions, images, info, expert metadata)."""
    obs, info = env.reset(seed=seed)
    if plan is None:
        expert = expert or env.expert()
        expert.reset(obs, info, np.random.default_rng([seed, 1]))
    states, actions, images = [], [], []
    for t in range(env.max_steps):
        a = expert.act(obs) if plan is None else plan[min(t, len(plan) - 1)]
        states.append(obs["observation.state"])
        images.append([obs[k] for k in sorted(obs) if k.startswith("observation.images.")])
        actions.append(np.asarray(a))
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    return np.array(states), np.array(actions), images, info, (expert.metadata if plan is None else {})


@pytest.mark.parametrize("name", ["obstacle", "pick_place"])
def test_expert_succeeds_on_100_seeded_episodes(name):
    cfg = preset("env", "obstacle") if name == "obstacle" else preset("env", "pick_place", cameras=[])
    env = make_env(cfg)
    expert = env.expert()
    results, sides = [], []
    for seed in range(100):
        *_, info, meta = rollout(env, seed, expert)
        results.append(info["is_success"])
        sides.append(meta.get("expert_side"))
        if name == "obstacle":
            assert info["collision"] is False or not info["is_success"]
    assert sum(results) >= 95, f"{name}: expert succeeded on {sum(results)}/100"
    if name == "obstacle":
        assert set(sides) == {"left", "right"}


def test_obstacle_expert_coin_is_fair():
    env = make_env(preset("env", "obstacle"))
    obs, info = env.reset(seed=0)
    ex = env.expert()
    left = 0
    for k in range(2000):
        ex.reset(obs, info, np.random.default_rng([k, 1]))
        left += ex.metadata["expert_side"] == "left"
    assert 0.46 <= left / 2000 <= 0.54  # 50/50 within ~3.6 standard deviations


def test_recorded_sides_are_balanced_within_40_60_percent():
    """The recorder hands the expert its sides in permuted pairs: 50/50, never drifting."""
    from robo.teleop.scripted import ScriptedTeleop

    for seed in range(5):
        teleop = ScriptedTeleop(None, make_env(preset("env", "obstacle")), seed=seed)
        sides = [teleop.mode(ep) for ep in range(100)]
        assert sides.count("left") == 50
        assert {tuple(sides[i:i + 2]) for i in range(0, 100, 2)} == {("left", "right"), ("right", "left")}
    for n in range(1, 30):
        left = sum(teleop.mode(ep) == "left" for ep in range(n))
        assert abs(left - n / 2) <= 0.5


def test_obstacle_sides_share_the_path_until_the_approach_point():
    """Left and right take the same way towards the post and part only near it (mirror images)."""
    cfg = preset("env", "obstacle")
    env = make_env(cfg)
    hands = {}
    for side in ("left", "right"):
        obs, info = env.reset(seed=5)
        ex = env.expert()
        ex.reset(obs, info, np.random.default_rng(0), mode=side)
        hand = [obs["observation.state"][2:4]]
        for _ in range(env.max_steps):
            obs, _, terminated, truncated, info = env.step(ex.act(obs))
            hand.append(obs["observation.state"][2:4])
            if terminated or truncated:
                break
        assert info["is_success"], side
        hands[side] = np.array(hand)
    n = min(len(hands["left"]), len(hands["right"]))
    left, right = hands["left"][:n], hands["right"][:n]
    before = left[:, 1] < cfg.obstacle_center[1] - cfg.expert_approach
    gap = np.linalg.norm(left - right, axis=1)
    assert before.sum() >= 10 and gap[before].max() < 0.015, gap[before].max()
    beside = np.abs(left[:, 1] - cfg.obstacle_center[1]) < 0.01
    assert beside.any() and gap[beside].min() > 0.1  # one passes each side of the post
    assert left[beside, 0].max() < cfg.obstacle_center[0] < right[beside, 0].min()


def test_obstacle_expert_side_is_independent_of_the_start():
    env = make_env(preset("env", "obstacle"))
    obs, info = env.reset(seed=3)
    sides = set()
    for k in range(20):  # one start, different expert draws: both sides occur
        ex = env.expert()
        ex.reset(obs, info, np.random.default_rng(k))
        sides.add(ex.metadata["expert_side"])
    assert sides == {"left", "right"}


def test_the_mean_of_left_and_right_collides_with_the_obstacle():
    """What an MSE policy averaging the two modes would do: drive into the post."""
    env = make_env(preset("env", "obstacle"))

    class Draw:  # an rng stand-in forcing the side
        def __init__(self, u):
            self.u = u

        def random(self):
            return self.u

        def uniform(self, a, b):
            return 0.5 * (a + b)

    collided = 0
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        plans = []
        for u in (0.1, 0.9):
            ex = env.expert()
            ex.reset(obs, info, Draw(u))
            plans.append(ex._plan)
        assert {ex.metadata["expert_side"]} <= {"left", "right"}
        *_, info, _ = rollout(env, seed, plan=(plans[0] + plans[1]) / 2)
        collided += info["collision"] and not info["is_success"]
    assert collided == 20


@pytest.mark.parametrize("name", ["obstacle", "pick_place"])
def test_same_seed_same_episode_including_images(name):
    cfg = (preset("env", "obstacle", cameras=["top"], episode_seconds=1.0) if name == "obstacle"
           else preset("env", "pick_place", episode_seconds=1.0))
    env_a, env_b = make_env(cfg), make_env(cfg)
    sa, aa, ia, _, ma = rollout(env_a, 11)
    sb, ab, ib, _, mb = rollout(env_b, 11)
    assert np.array_equal(sa, sb) and np.array_equal(aa, ab) and ma == mb
    assert all(np.array_equal(x, y) for fa, fb in zip(ia, ib, strict=False) for x, y in zip(fa, fb, strict=False))
    sc, _ac, *_ = rollout(env_a, 12)
    assert not (sc.shape == sa.shape and np.array_equal(sc, sa))
    env_a.close()
    env_b.close()


def test_metadata_and_features():
    env = make_env(preset("env", "pick_place", episode_seconds=0.2))
    obs, info = env.reset(seed=5)
    meta = info["episode_metadata"]
    assert meta["seed"] == 5 and len(meta["cube"]) == 2 and len(meta["bin"]) == 2 and "cube_yaw" in meta
    feats = env.features
    assert set(obs) == {k for k in feats if k != "action"}
    for key, value in obs.items():
        assert list(value.shape) == feats[key]["shape"], key
        assert value.dtype == (np.uint8 if feats[key]["dtype"] == "video" else np.float32)
    assert feats["action"]["shape"] == [6] and feats["action"]["names"][-1] == "gripper"
    assert env.observation_space.contains(obs)
    top = obs["observation.images.top"].astype(int)
    red = (top[..., 0] > 150) & (top[..., 1] < 90) & (top[..., 2] < 90)
    assert red.sum() >= 4, "the cube is visible from the top camera"
    assert obs["observation.images.wrist"].std() > 5


def test_obstacle_state_is_joints_and_hand():
    env = make_env(preset("env", "obstacle"))
    obs, info = env.reset(seed=0)
    state = obs["observation.state"]
    assert env.features["observation.state"]["names"] == ["shoulder", "elbow", "hand_x", "hand_y"]
    np.testing.assert_allclose(state[2:], env.hand_position(), atol=1e-5)
    np.testing.assert_allclose(state[2:], info["episode_metadata"]["start"], atol=1e-4)


@pytest.mark.filterwarnings("ignore:.*(symmetric|infinity).*:UserWarning")
def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    env = make_env(preset("env", "obstacle", cameras=["top"]))
    check_env(env, skip_render_check=True)


def test_robo_sets_headless_rendering_before_mujoco_loads():
    """In a fresh process without MUJOCO_GL, importing a task picks EGL (conftest sets nothing)."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "LP_NUM_THREADS")}
    code = ("import robo.env.obstacle.task, os, mujoco; "
            "print(os.environ['MUJOCO_GL'], os.environ['LP_NUM_THREADS'], mujoco.GLContext.__module__)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    gl, threads, module = out.stdout.split()
    assert (gl, threads) == ("egl", "0") and "egl" in module


def test_render_gives_the_top_view_without_adding_cameras_to_observations():
    env = make_env(preset("env", "obstacle"))
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (96, 96, 3) and img.dtype == np.uint8 and img.std() > 5
    obs, *_ = env.step(np.array([0.3, 2.0]))
    assert list(obs) == ["observation.state"]
    env.close()


def test_obstacle_realised_side_is_the_side_the_hand_passed_the_post_on():
    from robo.config import preset

    env = preset("env", "obstacle").build()
    cx, cy = env.cfg.obstacle_center
    left = [[cx, 0.08], [cx - 0.07, cy], [cx, 0.25]]
    right = [[cx, 0.08], [cx + 0.07, cy + 0.001], [cx, 0.25]]
    assert env.realised(left) == {"expert_side": "left"} and env.realised(right) == {"expert_side": "right"}
    assert env.realised([[cx, 0.08], [cx, cy - 0.05]]) == {}  # never got level with the post
    # the expert's own paths are judged as the side it chose
    for seed in range(4):
        env.reset(seed=seed)
        expert = env.expert()
        obs, info = env.reset(seed=seed)
        expert.reset(obs, info, np.random.default_rng(seed))
        path = [list(env.hand_position())]
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(expert.act(obs))
            path.append(list(env.hand_position()))
            done = term or trunc
        assert env.realised(path) == {"expert_side": expert.metadata["expert_side"]}, seed
    env.close()


def test_pick_place_classifies_its_failures():
    """Never lifted: missed_grasp; carried and still held at the time limit: held_at_timeout;
    carried and let go short of the bin: dropped."""
    env = make_env(preset("env", "pick_place", cameras=[], episode_seconds=2.0))
    env.reset(seed=3)
    for _ in range(env.max_steps):  # holding still at home
        env.step(env.home)
    assert env.failure_mode() == "missed_grasp"
    env = make_env(preset("env", "pick_place", cameras=[], episode_seconds=3.0))
    _, actions, _, info, _ = rollout(env, 3)  # the expert cut off at 3 s, the cube in the air
    assert not info["is_success"] and env.failure_mode() == "held_at_timeout"
    plan = np.concatenate([actions, np.repeat(actions[-1:], 30, 0)])
    plan[80:, -1] = 0.032  # the same plan with the gripper opened in mid-carry
    env = make_env(preset("env", "pick_place", cameras=[], episode_seconds=4.0))
    *_, info, _ = rollout(env, 3, plan=plan)
    assert not info["is_success"] and env.failure_mode() == "dropped"


def test_obstacle_failures_are_collisions_or_timeouts():
    env = make_env(preset("env", "obstacle", episode_seconds=1.0))
    obs, _ = env.reset(seed=0)
    for _ in range(env.max_steps):
        env.step(obs["observation.state"][:2])  # standing still: never reaches the goal
    assert env.failure_mode() == "timeout"
    env.collision = True
    assert env.failure_mode() == "collision"
