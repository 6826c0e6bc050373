"""An eval episode on pick_place_multi records whether the policy came down to the named cube
(`reached_instructed`), grasped or not, and metrics/report carry its rate."""

from __future__ import annotations

import numpy as np
import torch
from robo_testing import config

from robo.env import make_env
from robo.eval.metrics import summarize
from robo.eval.report import markdown
from robo.eval.rollout import run_episode
from robo.robot import make_robot

PHRASINGS = ["put the {object} cube on the {target} pad"]


class GoesFor:
    """A stand-in policy: the scripted expert sent to `cube` (or the episode's own with None),
    gripper kept open when `grasp` is False."""

    def __init__(self, env, cube: str | None, grasp: bool = True):
        self.env, self.cube, self.grasp = env, cube, grasp
        self.expert = None

    def reset(self):
        self.expert = None

    def select_action(self, batch, generator=None):
        obs = {"observation.state": batch["observation.state"][0].numpy()}
        if self.expert is None:
            info = {"episode_metadata": dict(self.env._episode_metadata)}
            if self.cube:
                info["episode_metadata"]["object"] = self.cube
            self.expert = self.env.expert()
            self.expert.reset(obs, info, np.random.default_rng(0))
        action = np.array(self.expert.act(obs), dtype=np.float32)
        if not self.grasp:
            action[-1] = self.env.home[-1]
        return torch.from_numpy(action)[None]


def test_reached_instructed_tells_going_for_the_named_cube_from_going_for_another(tmp_path):
    cfg = config(tmp_path, "env=pick_place_multi", "env.cameras=[]", "robot=direct")
    env = make_env(cfg.env)
    robot = make_robot(cfg.robot, env, str(tmp_path / "cal"))
    robot.connect()
    seed = 100003
    env.reset(seed=seed)
    named = env._episode_metadata["object"]
    other = next(o for o in env.objects if o != named)
    runs = {}
    for name, policy in (("expert", GoesFor(env, None)), ("no grasp", GoesFor(env, None, grasp=False)),
                         ("other", GoesFor(env, other))):
        runs[name] = run_episode(robot, policy, seed=seed, task="", latencies=[], phrasings=PHRASINGS)
    robot.disconnect()
    assert runs["expert"]["success"] and runs["expert"]["reached_instructed"] is True
    assert runs["no grasp"]["failure_mode"] == "missed_grasp" and runs["no grasp"]["reached_instructed"] is True
    assert runs["other"]["reached"] == other and runs["other"]["reached_instructed"] is False
    m = summarize(list(runs.values()))
    assert m["reached_instructed_rate"] == 2 / 3 and m["success_rate"] == 1 / 3
    table = markdown([{**m, "policy": "scripted"}])
    assert "reaches the named object |" in table.splitlines()[0] and " 67% |" in table.splitlines()[2]


def test_a_distractor_phrasing_names_another_cube_and_the_families_use_new_words(tmp_path):
    """{other_object} is a cube other than the named one, the same on the same seed; the synonym
    family uses none of the training phrasings' nouns for the cube and the pad."""
    from robo.eval.rollout import instruct

    cfg = config(tmp_path, "env=pick_place_multi", "env.cameras=[]", "robot=direct")
    env = make_env(cfg.env)
    distractor = list(cfg.env.heldout_families["distractor"])
    others = set()
    for seed in range(100000, 100012):
        obs, info = env.reset(seed=seed)
        text, fields = instruct(env, obs, info, seed, distractor)
        assert fields["other_object"] != fields["object"] and fields["other_object"] in env.objects
        assert f"the {fields['other_object']} cube" in text and f"the {fields['object']} cube" in text
        assert instruct(env, obs, info, seed, distractor) == (text, fields)
        others.add(fields["other_object"])
    assert others == set(env.objects)
    trained = {w for t in cfg.env.instructions for w in t.split()}
    assert {"cube", "block", "pad", "target"} <= trained
    for t in cfg.env.heldout_families["synonyms"]:
        assert not {"cube", "block", "pad", "target"} & set(t.split()), t
    env.close()
