"""Each policy learns: its loss drops on a small recorded dataset; the bimodal toy problem."""

from __future__ import annotations

import pytest
import torch
from policy_helpers import NAMES
from robo_testing import preset, tiny_policy

from robo.dataset.synthetic import make_dataset
from robo.policy import make_policy
from robo.train.data import read_meta, windowed_dataset
from robo.train.trainer import fit


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """6 episodes x 40 frames, state + one 32x32 camera, written through the real DatasetWriter."""
    return make_dataset(tmp_path_factory.mktemp("rec") / "ds", episodes=6, frames=40,
                        cameras=("top",), dim=4, action_dim=2, codec="h264", motion="bimodal")


@pytest.mark.parametrize("name", NAMES)
def test_loss_drops_on_a_recorded_dataset(name, recorded, tmp_path):
    fps, features, stats = read_meta(recorded)
    cfg = tiny_policy(name)
    dataset = windowed_dataset(recorded, cfg.delta_timestamps(fps, features))
    tcfg = preset("train", steps=150, batch_size=16, lr=2e-3 if name != "act" else 1e-3, warmup_steps=5,
                       log_every=10, save_every=1000)
    out = fit(cfg, tcfg, dataset, features=features, stats=stats, fps=fps, out_dir=tmp_path / "ckpt",
              show_progress=False)
    # the mean of the first 10 steps against the mean of the last 10
    assert out["final_loss"] < 0.6 * out["first_loss"], out
    assert (tmp_path / "ckpt" / "model.safetensors").is_file()


STATE_1D = {"observation.state": {"dtype": "float32", "shape": [1]}, "action": {"dtype": "float32", "shape": [1]}}
STATS_1D = {k: {"mean": [0.0], "std": [1.0], "min": [-1.0], "max": [1.0]} for k in STATE_1D}


def train_toy(name: str, steps: int, **overrides):
    """Same input every time; the target chunk is all -1 or all +1 with equal odds."""
    torch.manual_seed(0)
    cfg = tiny_policy(name, cameras=[], **overrides)
    policy = make_policy(cfg, STATE_1D, STATS_1D)
    opt = torch.optim.AdamW(policy.parameters(), lr=2e-3)
    b = 64
    for _ in range(steps):
        sign = torch.randint(0, 2, (b, 1, 1)).float() * 2 - 1
        batch = {"observation.state": torch.zeros(b, cfg.n_obs_steps, 1),
                 "action": sign.expand(b, cfg.horizon, 1).clone()}
        loss, _ = policy.compute_loss(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    chunks = policy.predict_action_chunk({"observation.state": torch.zeros(400, 1)}, torch.Generator().manual_seed(1))
    return chunks[:, :, 0].mean(1)


def test_bimodal_toy_generative_policies_keep_both_modes_bc_averages():
    bc = train_toy("bc", 200, horizon=4, n_action_steps=2)
    assert bc.abs().max() < 0.2  # regression lands between the modes
    unet = dict(down_dims=[32, 64], time_embed_dim=32, horizon=4, n_action_steps=2, n_obs_steps=1)
    # flow's samples sharpen later: after 250 steps the share near a mode ranged 0.79-0.99 over
    # seeds 0-3 (and over machines), after 400 steps 0.94-0.98
    for name, steps in (("diffusion", 250), ("flow", 400)):
        m = train_toy(name, steps, **unet)
        positive = (m > 0).float().mean().item()
        assert 0.3 <= positive <= 0.7, (name, positive)
        assert (m.abs() > 0.7).float().mean().item() > 0.9, (name, m)  # samples sit near -1 or +1
        assert (m.abs() - 1).abs().mean().item() < 0.2, name
