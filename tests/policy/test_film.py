"""policy.film: the task conditions the camera encoder. It starts as the unconditioned encoder;
trained where the image shows two coloured squares and the instruction names the one to go to,
the policy goes to the named one, and told the other colour, to the other."""

from __future__ import annotations

import pytest
import torch
from policy_helpers import CAMERA_FEATS, CAMERA_STATS, SIZE
from robo_testing import tiny_policy, vision

from robo.errors import RoboError
from robo.policy import make_policy
from robo.policy.vision import ImageEncoder

FEATS, STATS = CAMERA_FEATS, CAMERA_STATS
COLOURS = ["red", "green"]


def scene(xs: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W): a red square at horizontal position xs[:, 0] and a green one at xs[:, 1] (in [0, 1])."""
    cols = torch.arange(SIZE).float()
    img = torch.zeros(len(xs), 3, SIZE, SIZE)
    for channel in range(2):
        centre = 3 + xs[:, channel, None] * (SIZE - 7)
        img[:, channel, 13:19, :] = ((cols[None] - centre).abs() <= 3).float()[:, None, :]
    return img


def tasks(named: torch.Tensor) -> list[str]:
    return [f"go to the {COLOURS[int(i)]} square" for i in named]


def train(name: str, steps: int, seed: int = 0, **values):
    torch.manual_seed(seed)
    size = {"down_dims": [32, 64], "time_embed_dim": 32} if name == "flow" else {}
    cfg = tiny_policy(name, cameras=None, film=True, **size, **values)
    policy = make_policy(cfg, FEATS, STATS)
    opt = torch.optim.AdamW(policy.parameters(), lr=2e-3)
    t, h = cfg.n_obs_steps, len(cfg.action_delta_indices())
    for _ in range(steps):
        xs, named = torch.rand(32, 2), torch.randint(0, 2, (32,))
        goal = xs[torch.arange(32), named]
        batch = {"observation.state": torch.zeros(32, t, 2),
                 "observation.images.top": scene(xs)[:, None].expand(32, t, 3, SIZE, SIZE),
                 "action": (2 * goal - 1)[:, None, None].expand(32, h, 1).clone(),
                 "action_is_pad": torch.zeros(32, h, dtype=torch.bool), "task": tasks(named)}
        loss, _ = policy(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return policy.eval()


def predict(policy, xs: torch.Tensor, named: torch.Tensor) -> torch.Tensor:
    obs = {"observation.state": torch.zeros(len(xs), 2), "observation.images.top": scene(xs), "task": tasks(named)}
    return policy.predict_action_chunk(obs, torch.Generator().manual_seed(0))[:, 0, 0]


def test_film_starts_as_the_unconditioned_encoder_then_reads_the_task():
    torch.manual_seed(0)
    cfg = vision(channels=[8, 16], keypoints=4, feature_dim=8)
    plain, film = ImageEncoder(cfg, (3, SIZE, SIZE)), ImageEncoder(cfg, (3, SIZE, SIZE), film_dim=2)
    film.load_state_dict(plain.state_dict(), strict=False)
    x, cond = torch.rand(4, 3, SIZE, SIZE), torch.eye(2)[[0, 1, 0, 1]]
    assert torch.equal(film(x, cond), plain(x))
    with torch.no_grad():
        film.film.weight.normal_()
    a, b = film(x[:1].expand(2, -1, -1, -1), torch.eye(2))
    assert not torch.allclose(a, b)
    with pytest.raises(RoboError, match="policy.film"):
        film(x)


FILM_VALUES = {"bc": {"task_words": COLOURS}, "vla": {}}


def film_errors(name: str, seed: int = 0) -> dict[str, float]:
    """`name` with FiLM trained 400 steps on the two squares: over both colours, the largest mean error
    to the named square and the smallest mean distance to the other one."""
    policy = train(name, 400, seed, **FILM_VALUES[name])
    xs = torch.stack(torch.meshgrid(torch.linspace(0.05, 0.95, 6), torch.linspace(0.05, 0.95, 6),
                                    indexing="ij"), -1).reshape(-1, 2)
    xs = xs[(xs[:, 0] - xs[:, 1]).abs() > 0.3]  # the two squares apart
    errs, others = [], []
    for i in range(2):
        got = predict(policy, xs, torch.full((len(xs),), i))
        errs.append((got - (2 * xs[:, i] - 1)).abs().mean().item())
        others.append((got - (2 * xs[:, 1 - i] - 1)).abs().mean().item())
    return {"err": max(errs), "other": min(others)}


@pytest.mark.parametrize("name", list(FILM_VALUES))
def test_a_film_policy_goes_to_the_square_its_instruction_names(name):
    got = film_errors(name)
    assert got["err"] < 0.2 and got["other"] > 2 * got["err"], (name, got)


def test_film_needs_a_task_input():
    with pytest.raises(Exception, match="film.*no task input"):
        tiny_policy("flow", cameras=None, film=True)
    with pytest.raises(Exception, match="film.*backbone"):
        tiny_policy("vla", cameras=None, film=True, backbone={"path": "/no/such/dir"})
