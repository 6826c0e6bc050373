"""benchmarks/instruction_probe.py: told each cube from the same reset, an actor that reads the
instruction fills the diagonal, one that ignores it one column."""

from __future__ import annotations

import numpy as np
from robo_testing import config, load_benchmark

from robo.env import make_env
from robo.robot import make_robot


def test_the_probe_tells_an_actor_that_reads_the_instruction_from_one_that_does_not(tmp_path):
    probe = load_benchmark("instruction_probe").probe
    cfg = config(tmp_path, "env=pick_place_multi", "env.cameras=[]", "robot=direct")
    env = make_env(cfg.env)
    robot = make_robot(cfg.robot, env, str(tmp_path / "cal"))
    robot.connect()
    experts = {}

    def reset_to(fixed):
        def reset(obs, info, colour, seed):
            meta = {**info["episode_metadata"], "object": fixed or colour}
            experts["now"] = env.expert()
            experts["now"].reset(obs, {**info, "episode_metadata": meta}, np.random.default_rng(seed))
        return reset

    def act(obs):
        return experts["now"].act(obs)

    reads = probe(env, robot, act, reset_to(None), steps=25, seeds=2)
    assert (reads == 2 * np.eye(3, dtype=int)).all()
    ignores = probe(env, robot, act, reset_to("green"), steps=25, seeds=2)
    assert ignores[:, 1].tolist() == [2, 2, 2] and ignores.sum() == 6
