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


def test_the_offline_probe_tells_an_instruction_that_picks_the_cube_from_noise_that_does():
    spread = load_benchmark("instruction_probe").spread
    where = {"red": np.array([1.0, 0.0]), "green": np.array([0.0, 1.0]), "blue": np.array([-1.0, 0.0])}
    objects = sorted(where)
    frames = [(f"put the {c} cube on the left pad", c, where[c]) for c in objects * 2]

    def reads(i, task, draw):  # the named cube's place, a little noise
        (colour,) = [c for c in objects if f" {c} " in task]
        return where[colour] + 0.01 * draw

    def noise_picks(i, task, draw):  # the draw picks the cube, whatever it is told
        return where[objects[draw % 3]]

    good, bad = spread(reads, frames, objects, 3), spread(noise_picks, frames, objects, 3)
    assert good["own_nearest"] == 1.0 and good["across_instructions"] > 10 * good["across_draws"]
    assert bad["across_instructions"] == 0.0 and bad["across_draws"] > 0.5
