"""Image policies use their images: on a task where the right action depends only on where a
square is in the camera image, each policy learns it; without the camera it cannot; blanking
the camera changes the prediction."""

from __future__ import annotations

import pytest
import torch
from policy_helpers import CAMERA_FEATS, CAMERA_STATS, SIZE
from robo_testing import tiny_policy

from robo.policy import make_policy

FEATS, STATS = CAMERA_FEATS, CAMERA_STATS


def squares(x: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W): a white 6-pixel square centred at horizontal position x in [0, 1]."""
    cols = torch.arange(SIZE).float()
    centre = 3 + x[:, None] * (SIZE - 7)
    mask = ((cols[None] - centre).abs() <= 3).float()  # (B, W)
    img = torch.zeros(len(x), 3, SIZE, SIZE)
    img[:, :, 13:19, :] = mask[:, None, None, :]
    return img


def batch(cfg, x: torch.Tensor) -> dict:
    b, t, h = len(x), cfg.n_obs_steps, len(cfg.action_delta_indices())
    return {"observation.state": torch.zeros(b, t, 2),
            "observation.images.top": squares(x)[:, None].expand(b, t, 3, SIZE, SIZE),
            "action": (2 * x - 1)[:, None, None].expand(b, h, 1).clone(),
            "action_is_pad": torch.zeros(b, h, dtype=torch.bool)}


def train(name: str, cameras, steps: int, seed: int = 0):
    torch.manual_seed(seed)
    cfg = tiny_policy(name, cameras=cameras, **({"down_dims": [32, 64], "time_embed_dim": 32} if name in
                                                 ("diffusion", "flow") else {}))
    policy = make_policy(cfg, FEATS, STATS)
    opt = torch.optim.AdamW(policy.parameters(), lr=2e-3)
    for _ in range(steps):
        loss, _ = policy(batch(cfg, torch.rand(32)))
        opt.zero_grad()
        loss.backward()
        opt.step()
    return cfg, policy


def predict(policy, x: torch.Tensor, blank: bool = False) -> torch.Tensor:
    images = torch.zeros(len(x), 3, SIZE, SIZE) if blank else squares(x)
    obs = {"observation.state": torch.zeros(len(x), 2), "observation.images.top": images}
    return policy.predict_action_chunk(obs, torch.Generator().manual_seed(0))[:, 0, 0]


def camera(name: str, seed: int = 0) -> dict[str, float]:
    """`name` trained 300 steps with the camera and without: the mean error with it (`err`), without it
    (`blind_err`), and how far blanking the image moves the prediction (`moved`)."""
    _, policy = train(name, None, 300, seed)
    x = torch.linspace(0.05, 0.95, 24)
    err = (predict(policy, x) - (2 * x - 1)).abs().mean().item()
    _, blind = train(name, [], 300, seed)
    blind_err = (predict(blind, x) - (2 * x - 1)).abs().mean().item()
    moved = (predict(policy, x) - predict(policy, x, blank=True)).abs().mean().item()
    return {"err": err, "blind_err": blind_err, "moved": moved}


@pytest.mark.parametrize("name", ["bc", "act", "diffusion", "flow"])
def test_the_policy_reads_its_camera(name):
    got = camera(name)
    assert got["err"] < 0.2, (name, got)
    # the same actions without any image: at best the mean, an error around 0.45
    assert got["blind_err"] > 0.35 and got["blind_err"] > 2 * got["err"], (name, got)
    assert got["moved"] > 0.2, (name, got)  # blanking the camera moves the prediction


def test_act_tells_its_cameras_apart():
    """Swapping two cameras' images changes ACT's prediction; without the camera embedding the
    transformer sees the same set of tokens (the issue's bug) and predicts exactly the same."""
    feats = {**FEATS, "observation.images.wrist": FEATS["observation.images.top"]}
    stats = {**STATS, "observation.images.wrist": STATS["observation.images.top"]}
    torch.manual_seed(0)
    policy = make_policy(tiny_policy("act", cameras=None), feats, stats).eval()
    a, b = squares(torch.tensor([0.2, 0.7])), squares(torch.tensor([0.9, 0.1]))

    def chunk(top, wrist):
        obs = {"observation.state": torch.zeros(2, 2), "observation.images.top": top,
               "observation.images.wrist": wrist}
        return policy.predict_action_chunk(obs, torch.Generator().manual_seed(0))

    assert policy.image_keys == ["observation.images.top", "observation.images.wrist"]
    assert not torch.allclose(chunk(a, b), chunk(b, a), atol=1e-6)
    with torch.no_grad():
        policy.camera_embed.zero_()
    assert torch.allclose(chunk(a, b), chunk(b, a), atol=1e-5)
