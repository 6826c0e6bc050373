"""pick_place's expert: the carry never halts in mid-air, and the grasp-roll flip the
benchmarks/grasp_flip.py table bins by is the expert's own."""

from __future__ import annotations

import numpy as np
from robo_testing import load_benchmark, preset

from robo.env import make_env
from robo.env.pick_place.task import GRIP_CLOSED, GRIP_OPEN


def planned(env, seed: int):
    obs, info = env.reset(seed=seed)
    expert = env.expert()
    expert.reset(obs, info)
    return expert, info["episode_metadata"]


def test_the_arm_keeps_moving_from_the_grasp_until_the_release():
    env = make_env(preset("env", "pick_place", cameras=[]))
    for seed in range(3):
        expert, _ = planned(env, seed)
        plan = expert._plan
        grip = plan[:, -1]
        closed = np.flatnonzero(grip <= GRIP_CLOSED + 1e-6)  # from the end of the squeeze ...
        opening = np.flatnonzero((np.arange(len(plan)) > closed[-1]) & (grip > GRIP_CLOSED + 1e-6))
        carry = plan[closed[0] + 1:opening[0] - 1, :-1]  # ... to the release
        steps = np.abs(np.diff(carry, axis=0)).max(axis=1)[3:-3]  # leaving grasp and release aside
        # keyframes at the lift's top and above the bin (the first version) stop there: < 1e-3 rad
        assert len(carry) > 30 and steps.min() > 2e-3, (seed, steps.min())
        assert grip[opening[-1]] == np.float32(GRIP_OPEN)


def test_the_flip_distance_is_where_the_experts_grasp_roll_jumps():
    flip = load_benchmark("grasp_flip")
    assert flip.flip_distance([0.2, 0.0], np.radians(45)) == np.float64(0.0)
    assert abs(flip.flip_distance([0.2, 0.0], np.radians(30)) - 15) < 1e-9
    assert abs(flip.flip_distance([0.2, 0.0], 0.0) - 45) < 1e-9
    env = make_env(preset("env", "pick_place", cameras=[]))
    expert, meta = planned(env, 0)
    cube = np.asarray(meta["cube"])
    pan = np.arctan2(cube[1], cube[0])
    rolls = []
    for side in (-1, 1):  # the cube turned 2 degrees either side of the flip
        yaw = pan - np.radians(45) + side * np.radians(2)
        assert abs(flip.flip_distance(cube, yaw) - 2) < 1e-9
        expert.plan(cube, yaw, np.asarray(meta["bin"]), 0.07)
        rolls.append(expert.metadata["grasp_yaw"] - yaw)
    assert abs(abs(rolls[1] - rolls[0]) - np.pi / 2) < 1e-5


def test_roll_noise_grasps_off_the_cubes_axis_and_still_places_it():
    exact = make_env(preset("env", "pick_place", cameras=[]))
    noisy = make_env(preset("env", "pick_place", cameras=[], expert_roll_noise=0.5))
    widths, offsets = [], []
    for seed in range(6):
        obs, info = exact.reset(seed=seed)
        plain = exact.expert()
        plain.reset(obs, info, np.random.default_rng(seed))
        assert "roll_offset" not in plain.metadata  # no noise: the plan, and the metadata, as before
        obs, info = noisy.reset(seed=seed)
        expert = noisy.expert()
        expert.reset(obs, info, np.random.default_rng(seed))
        offset = expert.metadata["roll_offset"]
        assert abs(expert.metadata["grasp_yaw"] - plain.metadata["grasp_yaw"] - offset) < 1e-5
        held, done = [], False
        while not done:
            obs, _, term, trunc, info = noisy.step(expert.act(obs))
            if noisy.cube_touches_fingers() and noisy.cube_position()[2] > 0.05:
                held.append(float(noisy.data.qpos[noisy._finger_r_adr]))
            done = term or trunc
        assert info["is_success"], (seed, np.degrees(offset))
        widths.append(np.median(held))
        offsets.append(abs(offset))
    # the widest carry is the grasp furthest off the axis: held across the diagonal, wider than exact
    assert widths[int(np.argmax(offsets))] > 0.017 > min(widths)


def test_episode_details_give_the_held_width_and_when_the_cube_left_the_fingers():
    env = make_env(preset("env", "pick_place", cameras=[]))
    for opens_at in (None, 95):  # the expert's own release, then the gripper opened in mid-carry
        obs, info = env.reset(seed=0)
        expert = env.expert()
        expert.reset(obs, info)
        done, step = False, 0
        while not done:
            action = expert.act(obs)
            if opens_at is not None and step >= opens_at:
                action = np.array(action)
                action[-1] = GRIP_OPEN
            obs, _, term, trunc, info = env.step(action)
            step += 1
            done = term or trunc
        details = env.episode_details()
        assert abs(details["held_width"] - env.cfg.cube_size / 2) < 1.5e-3  # held square: half the edge
        if opens_at is None:
            assert info["is_success"]
            assert details["released_at"] > int(np.flatnonzero(expert._plan[:, -1] <= GRIP_CLOSED + 1e-6)[-1])
        else:
            assert env.failure_mode() == "dropped"
            assert opens_at < details["released_at"] <= opens_at + 10
    env.reset(seed=1)
    assert env.episode_details() == {"held_width": None, "released_at": None}
