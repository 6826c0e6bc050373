"""vla's classifier-free guidance: instruction_dropout in training, guidance_scale at inference."""

from __future__ import annotations

import json

import torch
from policy_helpers import LEFT_RIGHT, STATE_1D, STATS_1D, follows_left_right, mean_over, train_left_right
from robo_testing import tiny_policy

from robo.policy import make_policy

STATE, STATS = STATE_1D, STATS_1D


def test_the_guided_velocity_is_the_untold_one_plus_the_scaled_difference():
    torch.manual_seed(0)
    policy = make_policy(tiny_policy("vla", cameras=[], guidance_scale=3.0), STATE, STATS).eval()
    batch = {"observation.state": torch.randn(2, 1, 1), "task": ["go left", "go a long way round to the right"]}
    x = torch.randn(2, policy.config.horizon, 1)
    with torch.no_grad():
        nobs = policy.normalize_obs(batch)
        b, _, velocity = policy.velocity_field(nobs, batch)
        told, told_pad = policy.encode_prefix(nobs, batch)
        none, none_pad = policy.encode_prefix(nobs, {**batch, "task": ["", ""]})
        for i, t in enumerate(policy._times()):
            tau = torch.full((2,), t)
            v_told, v_none = policy.velocity_of(x, tau, told, told_pad), policy.velocity_of(x, tau, none, none_pad)
            assert torch.allclose(velocity(x, i), v_none + 3.0 * (v_told - v_none), atol=1e-5), t
        policy.config.guidance_scale = 1.0  # off: the told velocity alone
        _, _, plain = policy.velocity_field(nobs, batch)
        assert torch.allclose(plain(x, 0), policy.velocity_of(x, torch.zeros(2), told, told_pad), atol=1e-5)
    assert b == 2


def test_instruction_dropout_tells_that_share_of_training_samples_nothing():
    policy = make_policy(tiny_policy("vla", cameras=[], instruction_dropout=0.25), STATE, STATS)
    seen = []
    encode = policy.encode_prefix
    policy.encode_prefix = lambda nobs, batch: (seen.append(list(batch["task"])), encode(nobs, batch))[1]
    b = 400
    tasks = [f"instruction {i}" for i in range(b)]
    torch.manual_seed(0)
    h = policy.config.horizon
    policy.compute_loss({"observation.state": torch.zeros(b, 1, 1), "action": torch.zeros(b, h, 1), "task": tasks})
    (told,) = seen
    blank = [i for i, t in enumerate(told) if t == ""]
    assert 70 <= len(blank) <= 130 and all(told[i] == tasks[i] for i in range(b) if i not in blank)


def toward_told(policy) -> float:
    """How far the chunks' mean goes the told way (+1: all the way; 0: as far one way as the other)."""
    moved = 0.0
    for task, sign in LEFT_RIGHT.items():
        obs = {"observation.state": torch.zeros(100, 1), "task": [task] * 100}
        moved += float((policy.predict_action_chunk(obs, torch.Generator().manual_seed(1))[:, :, 0].mean(1)
                        * sign).mean()) / 2
    return moved


def guidance(seed: int = 0) -> dict[str, float]:
    """vla five steps into go left / go right (20% of samples told nothing), unguided (scale 1) and guided
    (scale 3): the share that goes the told way and how far the chunks move towards it."""
    policy = train_left_right("vla", 5, seed, instruction_dropout=0.2)
    out = {}
    for name, scale in (("plain", 1.0), ("guided", 3.0)):
        policy.config.guidance_scale = scale
        out[name], out[f"{name}_toward"] = follows_left_right(policy), toward_told(policy)
    return out


def test_guidance_follows_an_instruction_the_policy_has_only_begun_to_read():
    """Five steps in, the instruction moves the chunks a little; a scale of 3 moves them about three times
    as far (2.2-2.9x on each of seeds 0-4; without guidance the ratio is 1) and nearly all go the told way."""
    got = mean_over(guidance, [0, 1, 2])
    assert got["guided_toward"] >= 2 * got["plain_toward"] > 0, got
    assert got["guided"] >= 0.95 and got["guided"] > got["plain"], got


def test_a_vla_checkpoint_from_before_guidance_loads_and_acts_the_same(tmp_path):
    from robo.train.checkpoint import load_policy, save_checkpoint

    policy = make_policy(tiny_policy("vla", cameras=[]), STATE, STATS)
    save_checkpoint(tmp_path / "c", policy, stats=STATS, fps=30, step=1)
    config = json.loads((tmp_path / "c" / "config.json").read_text())
    for key in ("keypoint_tokens", "instruction_dropout", "guidance_scale", "entity_tokens", "entity_grounding",
                "instruction_tokens", "grounding_contrast"):
        del config["policy"][key]
    (tmp_path / "c" / "config.json").write_text(json.dumps(config))
    obs = {"observation.state": torch.zeros(1, 1), "task": ["go left"]}
    back = load_policy(tmp_path / "c")
    assert back.config.guidance_scale == 1.0 and back.config.instruction_dropout == 0.0
    assert not back.config.entity_tokens and not back.config.entity_grounding
    assert back.config.instruction_tokens and not back.config.grounding_contrast
    g = torch.Generator
    assert torch.equal(back.predict_action_chunk(obs, g().manual_seed(0)),
                       policy.eval().predict_action_chunk(obs, g().manual_seed(0)))


def test_eval_sets_the_scale_on_a_trained_checkpoint_and_other_policies_refuse_it():
    import pytest

    from robo.errors import RoboError

    policy = make_policy(tiny_policy("vla", cameras=[]), STATE, STATS)
    policy.set_execution(guidance_scale=2.5)
    assert policy.config.guidance_scale == 2.5 and policy.execution()["guidance_scale"] == 2.5
    with pytest.raises(RoboError, match="guidance_scale=2.0: flow has no classifier-free guidance"):
        make_policy(tiny_policy("flow", cameras=[]), STATE, STATS).set_execution(guidance_scale=2.0)
