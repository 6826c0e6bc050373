"""Adding a policy or a task touches only its own files: a module, a YAML, a test (this one)."""

from __future__ import annotations

import dataclasses
import shutil

import pytest
import torch
from robo_testing import ROOT

from robo.config import compose, typed, validate
from robo.config.schema import param
from robo.policy import POLICIES
from robo.policy.bc import BCConfig
from robo.policy.bc.model import BCPolicy


@dataclasses.dataclass
class DampedConfig(BCConfig):
    """The exercise: bc with its chunk scaled towards the current state."""

    damping: float = param("fraction of each predicted step kept", min=0.0)

    def build(self, features, stats, *, load_pretrained: bool = True):
        return DampedPolicy(self, features, stats, load_pretrained=load_pretrained)


class DampedPolicy(BCPolicy):
    name = "damped"

    def predict_normalized(self, nobs, batch, generator):
        return super().predict_normalized(nobs, batch, generator) * self.config.damping


@pytest.fixture
def damped(tmp_path):
    POLICIES.register("damped", DampedConfig)
    project = tmp_path / "project"
    shutil.copytree(ROOT / "conf", project / "conf")
    yaml = "defaults:\n  - bc\n  - _self_\n\nname: damped\ndamping: 0.5\n"
    (project / "conf" / "policy" / "damped.yaml").write_text(yaml)
    yield project
    POLICIES.unregister("damped")


def test_a_new_policy_needs_only_its_module_yaml_and_test(damped, tmp_path):
    from robo.dataset.synthetic import make_dataset
    from robo.train.checkpoint import load_policy
    from robo.train.data import read_meta, windowed_dataset
    from robo.train.trainer import fit

    cfg = validate(compose(["policy=damped", "policy.hidden_dims=[32]", "train.steps=4", "train.batch_size=8",
                            "train.log_every=2"], root=damped))
    policy = typed(cfg.policy)
    assert isinstance(policy, DampedConfig) and policy.damping == 0.5 and policy.horizon == 16  # bc's values
    assert "damped" in POLICIES.names()
    data = make_dataset(tmp_path / "ds", episodes=2, frames=30, cameras=(), dim=4, action_dim=2, codec="h264",
                        motion="bimodal")
    fps, features, stats = read_meta(data)
    fit(policy, typed(cfg.train), windowed_dataset(data, policy.delta_timestamps(fps, features)), features=features,
        stats=stats, fps=fps, out_dir=tmp_path / "ckpt", show_progress=False)
    loaded = load_policy(tmp_path / "ckpt")  # the checkpoint names the policy, not a module path
    assert isinstance(loaded, DampedPolicy) and loaded.config.damping == 0.5
    chunk = loaded.predict_action_chunk({"observation.state": torch.zeros(1, 4)})
    assert chunk.shape == (1, 16, 2)


def test_the_new_policy_documents_itself_in_help(damped):
    from robo.config.docs import parameters

    text = parameters(["policy"], damped)
    assert "damped" in text  # listed among the choices


def test_a_new_task_needs_only_its_module_yaml_and_test(tmp_path):
    from robo.env import ENVS, make_env
    from robo.env.obstacle import ObstacleConfig

    @dataclasses.dataclass
    class WideConfig(ObstacleConfig):
        """The exercise: the obstacle task with a wider post."""

    ENVS.register("wide", WideConfig)
    try:
        project = tmp_path / "project"
        shutil.copytree(ROOT / "conf", project / "conf")
        (project / "conf" / "env" / "wide.yaml").write_text("defaults:\n  - obstacle\n  - _self_\n\nname: wide\n"
                                                           "obstacle_radius: 0.04\n")
        cfg = validate(compose(["env=wide"], root=project))
        env = make_env(cfg.env)
        assert env.cfg.obstacle_radius == 0.04
        obs, _ = env.reset(seed=0)
        assert obs["observation.state"].shape == (4,)
        env.close()
    finally:
        ENVS.unregister("wide")
