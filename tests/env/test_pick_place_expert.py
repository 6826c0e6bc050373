"""pick_place's expert: the carry never halts in mid-air, and the grasp-roll flip the
benchmarks/grasp_flip.py table bins by is the expert's own."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
from robo_testing import preset

from robo.env import make_env
from robo.env.pick_place.task import GRIP_CLOSED, GRIP_OPEN

ROOT = Path(__file__).resolve().parents[2]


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
    spec = importlib.util.spec_from_file_location("grasp_flip", ROOT / "benchmarks" / "grasp_flip.py")
    flip = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(flip)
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
