"""The policy interface: shapes, windows, the action queue, normalisation, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from policy_helpers import NAMES, table_stats
from robo_testing import tiny_policy

from robo.dataset.synthetic import features as synthetic_features
from robo.errors import RoboError
from robo.policy import POLICIES, make_policy
from robo.policy.base import observation_to_batch
from robo.policy.normalize import Normalizer

FEATS = synthetic_features(cameras=("top",), size=32, dim=4, action_dim=3)


def batch_for(cfg, b=4):
    dts = cfg.delta_timestamps(30, FEATS)
    batch = {}
    for key, deltas in dts.items():
        shape = [3, 32, 32] if key.startswith("observation.images.") else FEATS[key]["shape"]
        batch[key] = torch.rand(b, len(deltas), *shape)
    batch["action_is_pad"] = torch.zeros(b, len(dts["action"]), dtype=torch.bool)
    batch["task"] = ["move the point to the goal"] * b  # language must fit the interface
    return batch


def test_registry_names_and_typo():
    assert POLICIES.names() == sorted(NAMES)
    with pytest.raises(RoboError, match="did you mean 'diffusion'"):
        POLICIES.config("difusion")


def test_delta_timestamps_follow_the_config():
    d = tiny_policy("diffusion", n_obs_steps=2, horizon=8).delta_timestamps(10, FEATS)
    assert d["observation.state"] == [-0.1, 0.0]
    assert d["observation.images.top"] == [-0.1, 0.0]
    assert d["action"] == pytest.approx([k / 10 for k in range(-1, 7)])
    d = tiny_policy("act", horizon=8, cameras=[]).delta_timestamps(10, FEATS)
    assert d == {"observation.state": [0.0], "action": pytest.approx([k / 10 for k in range(8)])}


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("cameras", [[], None])
def test_loss_and_chunk_shapes(name, cameras):
    torch.manual_seed(0)
    cfg = tiny_policy(name, cameras=cameras)
    policy = make_policy(cfg, FEATS, table_stats(FEATS))
    assert policy.image_keys == ([] if cameras == [] else ["observation.images.top"])
    loss, logs = policy.compute_loss(batch_for(cfg))
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    assert all(torch.isfinite(v).all() for v in logs.values())
    obs = {"observation.state": torch.rand(2, 4), "observation.images.top": torch.rand(2, 3, 32, 32),
           "task": ["go left", "go right"]}
    chunk = policy.predict_action_chunk(obs)
    assert chunk.shape == (2, policy.chunk_length, 3)
    assert policy.chunk_length == (8 if name in ("bc", "act") else 8 - cfg.n_obs_steps + 1)
    # a window of frames is accepted as well as a single frame
    window = {k: v.unsqueeze(1).repeat(1, 3, *[1] * (v.ndim - 1)) for k, v in obs.items() if k != "task"}
    window["task"] = obs["task"]
    assert policy.predict_action_chunk(window).shape == chunk.shape


@pytest.mark.parametrize("name", NAMES)
def test_select_action_queue(name, monkeypatch):
    cfg = tiny_policy(name, cameras=[])
    policy = make_policy(cfg, FEATS, table_stats(FEATS))
    calls = []
    real = policy.predict_action_chunk

    def spy(obs, generator=None):
        calls.append({k: v.clone() for k, v in obs.items() if torch.is_tensor(v)})
        return real(obs, generator)

    monkeypatch.setattr(policy, "predict_action_chunk", spy)
    states = [torch.full((1, 4), float(i)) for i in range(9)]
    actions = [policy.select_action({"observation.state": s, "task": ["go"]}) for s in states]
    assert all(a.shape == (1, 3) for a in actions)
    assert len(calls) == 3  # a chunk every n_action_steps = 4 calls
    # the window handed to the chunk predictor is the last n_obs_steps frames
    second = calls[1]["observation.state"]
    assert second.shape == (1, cfg.n_obs_steps, 4)
    assert second[0, -1, 0] == 4.0
    if cfg.n_obs_steps == 2:
        assert second[0, 0, 0] == 3.0
    policy.reset()
    policy.select_action({"observation.state": states[0], "task": ["go"]})
    assert len(calls) == 4


def test_act_temporal_ensembling_averages_overlapping_chunks(monkeypatch):
    cfg = tiny_policy("act", cameras=[], n_action_steps=1, temporal_ensemble_coeff=0.5)
    policy = make_policy(cfg, FEATS, table_stats(FEATS))
    chunks = iter([torch.arange(8.0).view(1, 8, 1).expand(1, 8, 3) + 10 * k for k in range(3)])
    monkeypatch.setattr(policy, "predict_action_chunk", lambda obs, generator=None: next(chunks))
    s = {"observation.state": torch.zeros(1, 4)}
    assert torch.allclose(policy.select_action(s), torch.zeros(1, 3))
    policy.select_action(s)
    third = policy.select_action(s)
    # proposals for step 2: chunk0[2]=2, chunk1[1]=11, chunk2[0]=20; weights exp(-0.5 i), oldest first
    w = np.exp(-0.5 * np.arange(3))
    assert third[0, 0].item() == pytest.approx(float((w * [2, 11, 20]).sum() / w.sum()), rel=1e-5)


def test_set_execution_switches_act_to_temporal_ensembling():
    policy = make_policy(tiny_policy("act", cameras=[]), FEATS, table_stats(FEATS))
    policy.set_execution(temporal_ensemble_coeff=0.01)
    assert policy.config.n_action_steps == 1 and policy.config.temporal_ensemble_coeff == 0.01
    assert policy.select_action({"observation.state": torch.zeros(1, 4)}).shape == (1, 3)
    with pytest.raises(RoboError, match="act option"):
        make_policy(tiny_policy("bc", cameras=[]), FEATS, table_stats(FEATS)).set_execution(temporal_ensemble_coeff=0.1)
    with pytest.raises(RoboError, match="n_action_steps"):
        policy.set_execution(n_action_steps=99)


@pytest.mark.parametrize("name", ["diffusion", "flow"])
def test_set_execution_changes_the_denoising_steps_without_retraining(name):
    policy = make_policy(tiny_policy(name, cameras=[]), FEATS, table_stats(FEATS))
    calls, step = [], policy.integrate_step
    policy.integrate_step = lambda *a: calls.append(1) or step(*a)  # one call per network evaluation
    obs = {"observation.state": torch.zeros(1, 4)}
    trained = policy.config.num_inference_steps
    policy.predict_action_chunk(obs)
    assert len(calls) == trained
    policy.set_execution(num_inference_steps=3)
    calls.clear()
    policy.predict_action_chunk(obs)
    assert len(calls) == 3 and policy.execution()["num_inference_steps"] == 3
    with pytest.raises(RoboError, match="one pass"):
        make_policy(tiny_policy("act", cameras=[]), FEATS, table_stats(FEATS)).set_execution(num_inference_steps=2)


@pytest.mark.parametrize("name", ["diffusion", "flow"])
def test_rtc_continues_the_actions_a_chunk_left(name, monkeypatch):
    policy = make_policy(tiny_policy(name, cameras=[], n_action_steps=3), FEATS, table_stats(FEATS))
    first = policy.predict_action_chunk({"observation.state": torch.zeros(1, 4)})
    guided, real = [], policy.predict_guided
    monkeypatch.setattr(policy, "predict_action_chunk", lambda obs, generator=None: first)

    def spy(obs, prefix, delay, generator=None):
        guided.append((prefix.clone(), delay))
        return real(obs, prefix, delay, generator)

    monkeypatch.setattr(policy, "predict_guided", spy)
    obs = {"observation.state": torch.zeros(1, 4)}
    for _ in range(4):
        policy.select_action(obs)
    assert guided == []  # off unless asked
    policy.set_execution(rtc=True)
    assert policy.execution()["rtc"] is True
    actions = [policy.select_action(obs) for _ in range(4)]
    assert len(guided) == 1 and guided[0][1] == 0  # the second chunk, nothing executed meanwhile
    assert torch.equal(guided[0][0], first[:, 3:])  # continuing what the first chunk left unexecuted
    assert torch.equal(actions[0], first[:, 0])
    policy.reset()
    policy.select_action(obs)
    assert len(guided) == 1  # a new episode starts from a plain chunk
    with pytest.raises(RoboError, match="no real-time chunking"):
        make_policy(tiny_policy("act", cameras=[]), FEATS, table_stats(FEATS)).set_execution(rtc=True)


@pytest.mark.parametrize("mode", ["mean_std", "min_max"])
def test_normalizer_round_trip(mode):
    feats = {"observation.state": {"dtype": "float32", "shape": [3]}}
    stats = {"observation.state": {"mean": [1.0, -2.0, 0.5], "std": [2.0, 0.5, 0.0],
                                   "min": [0.0, -3.0, 0.5], "max": [4.0, -1.0, 0.5]}}
    norm = Normalizer(feats, stats, {"STATE": mode})
    x = torch.tensor([[3.0, -1.5, 0.5]])
    y = norm.normalize("observation.state", x)
    if mode == "min_max":
        assert torch.allclose(y[0, :2], torch.tensor([0.5, 0.5]))
    else:
        assert torch.allclose(y[0, :2], torch.tensor([1.0, 1.0]))
    assert torch.allclose(norm.unnormalize("observation.state", y), x)
    assert not dict(norm.state_dict())  # stats live in their own checkpoint file


@pytest.mark.parametrize("mode", ["mean_std", "min_max"])
def test_a_dimension_constant_in_training_maps_to_zero_at_eval(mode):
    """Constant in the data (here 0.5 in every frame), another value at eval time: it must stay
    0 after normalisation, not be divided by ~0 (it was 4e7 with min_max's clamp_min(1e-8))."""
    feats = {"observation.state": {"dtype": "float32", "shape": [2]}}
    stats = {"observation.state": {"mean": [0.0, 0.5], "std": [1.0, 0.0], "min": [-1.0, 0.5], "max": [1.0, 0.5]}}
    norm = Normalizer(feats, stats, {"STATE": mode})
    y = norm.normalize("observation.state", torch.tensor([[0.3, 0.9]]))
    assert y[0, 1].item() == 0.0 and y[0, 0].item() == pytest.approx(0.3)
    assert norm.unnormalize("observation.state", torch.tensor([[0.3, 7.0]]))[0, 1].item() == 0.5
    assert norm.constant_dims("observation.state").tolist() == [False, True]


def test_missing_stats_and_bad_camera_are_user_errors():
    stats = table_stats(FEATS)
    del stats["action"]
    with pytest.raises(RoboError, match="action"):
        make_policy(tiny_policy("bc"), FEATS, stats)
    with pytest.raises(RoboError, match="policy.cameras"):
        make_policy(tiny_policy("bc", cameras=["wrist"]), FEATS, table_stats(FEATS))


def test_observation_from_env_layout():
    obs = {"observation.state": np.ones(4, np.float32),
           "observation.images.top": np.full((32, 32, 3), 255, np.uint8)}
    batch = observation_to_batch(obs, task="go")
    assert batch["observation.images.top"].shape == (1, 3, 32, 32)
    assert batch["observation.images.top"].max() == 1.0 and batch["task"] == ["go"]
    policy = make_policy(tiny_policy("bc"), FEATS, table_stats(FEATS))
    # uint8 HWC frames straight from an env are accepted too
    raw = {"observation.state": torch.ones(1, 4),
           "observation.images.top": torch.from_numpy(obs["observation.images.top"])[None]}
    assert torch.allclose(policy.predict_action_chunk(raw), policy.predict_action_chunk(batch))


ENV_FEATS = {**FEATS, "observation.environment_state": {"dtype": "float32", "shape": [6], "names": None}}


@pytest.mark.parametrize("name", NAMES)
def test_the_simulators_object_state_reaches_a_policy_only_when_it_asks(name):
    """observation.environment_state is an oracle: recorded or not, a policy reads it only with
    policy.environment_state=true, and then its chunk depends on it."""
    torch.manual_seed(0)
    stats = table_stats(ENV_FEATS)
    plain = make_policy(tiny_policy(name), ENV_FEATS, stats).eval()
    assert "observation.environment_state" not in plain.input_keys
    oracle = make_policy(tiny_policy(name, environment_state=True), ENV_FEATS, stats).eval()
    assert oracle.input_keys[:2] == ["observation.state", "observation.environment_state"]
    obs = {"observation.state": torch.zeros(2, 4), "observation.images.top": torch.rand(2, 3, 32, 32),
           "task": ["go left"] * 2}
    chunks = []
    for policy in (plain, oracle):
        for env_state in (torch.zeros(2, 6), torch.full((2, 6), 3.0)):
            g = torch.Generator().manual_seed(3)
            chunks.append(policy.predict_action_chunk({**obs, "observation.environment_state": env_state},
                                                      generator=g))
    assert torch.equal(chunks[0], chunks[1]) and not torch.equal(chunks[2], chunks[3])
    with pytest.raises(RoboError, match="environment_state=true: the dataset has no observation.environment_state"):
        make_policy(tiny_policy(name, environment_state=True), FEATS, table_stats(FEATS))


@pytest.mark.parametrize("name", NAMES)
def test_a_policy_without_state_ignores_the_arm_pose(name):
    torch.manual_seed(0)
    policy = make_policy(tiny_policy(name, state=False), FEATS, table_stats(FEATS)).eval()
    assert policy.input_keys == ["observation.images.top"]
    image = torch.rand(2, 3, 32, 32)
    g = [torch.Generator().manual_seed(3) for _ in range(2)]
    here = policy.predict_action_chunk({"observation.state": torch.zeros(2, 4), "observation.images.top": image,
                                        "task": ["go left"] * 2}, generator=g[0])
    there = policy.predict_action_chunk({"observation.state": torch.ones(2, 4), "observation.images.top": image,
                                         "task": ["go left"] * 2}, generator=g[1])
    assert torch.equal(here, there)
    with pytest.raises(RoboError, match="policy.state"):
        make_policy(tiny_policy(name, state=False, cameras=[]), FEATS, table_stats(FEATS))


def test_state_noise_perturbs_the_state_in_training_only(monkeypatch):
    torch.manual_seed(0)
    policy = make_policy(tiny_policy("bc", state_noise=0.5), FEATS, table_stats(FEATS))
    seen = []
    monkeypatch.setattr(policy, "loss", lambda nobs, action, mask, batch: (seen.append(nobs["observation.state"]),
                                                                             (torch.zeros(()), {}))[1])
    batch = batch_for(policy.config)
    clean = policy.normalize_obs(batch)["observation.state"]
    policy.train()
    policy.compute_loss(batch)
    policy.eval()
    policy.compute_loss(batch)
    noise = seen[0] - clean
    assert noise.std().item() == pytest.approx(0.5, rel=0.3)
    assert torch.equal(seen[1], clean)
