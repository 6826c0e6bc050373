"""1-D temporal conv U-Net with FiLM conditioning: the Diffusion Policy backbone (Chi et al.).

The conditioning vector is [time embedding, observation features]; every residual block maps
mish(cond) to a per-channel scale and bias that modulate its first conv block. Down levels halve
the time axis with a strided conv, up levels double it with a transposed conv after
concatenating the matching down level's output.

This is the reference model, used for training. Sampling runs a fast copy of it
(`robo.policy.unet_sampler.FastUNet`) that must agree with it.
"""

from __future__ import annotations

import itertools
import math

import torch
import torch.nn.functional as F
from torch import nn

from robo.errors import RoboError


def sinusoidal_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / (half - 1))
    args = t.float()[:, None] * freqs[None]
    return torch.cat([args.sin(), args.cos()], -1)


def mish(x: torch.Tensor) -> torch.Tensor:
    # PyTorch's fused mish has a slow CPU backward; the composite form trains ~1.5x faster
    return x * torch.tanh(F.softplus(x)) if torch.is_grad_enabled() else F.mish(x)


class ConvBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish on (B, C, L)."""

    def __init__(self, cin: int, cout: int, kernel: int, groups: int):
        super().__init__()
        self.conv = nn.Conv1d(cin, cout, kernel, padding=kernel // 2)
        self.norm = nn.GroupNorm(groups, cout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return mish(self.norm(self.conv(x)))


class ResBlock(nn.Module):
    """Two conv blocks, the first one's output FiLM-modulated by the condition, plus a residual."""

    def __init__(self, cin: int, cout: int, cond_dim: int, kernel: int, groups: int):
        super().__init__()
        self.block1 = ConvBlock(cin, cout, kernel, groups)
        self.block2 = ConvBlock(cout, cout, kernel, groups)
        self.film = nn.Linear(cond_dim, 2 * cout)  # applied to mish(cond)
        self.residual = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, bias = self.film(cond).unsqueeze(-1).chunk(2, 1)  # each (B, C, 1)
        h = self.block1(x) * scale + bias
        return self.block2(h) + self.residual(x)


class ConditionalUnet1D(nn.Module):
    def __init__(self, action_dim: int, global_cond_dim: int, down_dims: list[int], kernel: int = 5,
                 groups: int = 8, time_embed_dim: int = 128):
        super().__init__()
        if any(d % groups for d in down_dims):
            raise RoboError(f"policy.down_dims {down_dims} must be multiples of policy.n_groups={groups}")
        self.time_embed_dim = time_embed_dim
        self.time_mlp = nn.Sequential(
            nn.Linear(time_embed_dim, 4 * time_embed_dim), nn.Mish(), nn.Linear(4 * time_embed_dim, time_embed_dim)
        )
        cond = time_embed_dim + global_cond_dim
        dims = [action_dim, *down_dims]
        self.down = nn.ModuleList()
        for i, (cin, cout) in enumerate(itertools.pairwise(dims)):
            last = i == len(down_dims) - 1
            self.down.append(nn.ModuleList([
                ResBlock(cin, cout, cond, kernel, groups), ResBlock(cout, cout, cond, kernel, groups),
                nn.Identity() if last else nn.Conv1d(cout, cout, 3, 2, 1),
            ]))
        mid = down_dims[-1]
        self.mid = nn.ModuleList([ResBlock(mid, mid, cond, kernel, groups) for _ in range(2)])
        self.up = nn.ModuleList()
        pairs = list(itertools.pairwise(dims[1:]))[::-1]
        for cout, cin in pairs:  # every up level upsamples; the first level's skip is unused
            self.up.append(nn.ModuleList([
                ResBlock(2 * cin, cout, cond, kernel, groups), ResBlock(cout, cout, cond, kernel, groups),
                nn.ConvTranspose1d(cout, cout, 4, 2, 1),
            ]))
        self.final = ConvBlock(down_dims[0], down_dims[0], kernel, groups)
        self.final_out = nn.Conv1d(down_dims[0], action_dim, 1)
        self.downsampling = 2 ** (len(down_dims) - 1)

    def cond_embedding(self, t: torch.Tensor, global_cond: torch.Tensor) -> torch.Tensor:
        """mish([time embedding, obs features]): the input of every block's FiLM layer."""
        emb = self.time_mlp(sinusoidal_embedding(t, self.time_embed_dim))
        return mish(torch.cat([emb, global_cond], -1))

    def forward(self, x: torch.Tensor, t: torch.Tensor, global_cond: torch.Tensor) -> torch.Tensor:
        """x (B, H, A) noisy chunk, t (B,) times, global_cond (B, D) -> (B, H, A)."""
        cond = self.cond_embedding(t, global_cond)
        h = x.transpose(1, 2)  # channel-first for the convolutions
        skips = []
        for res1, res2, down in self.down:
            h = res2(res1(h, cond), cond)
            skips.append(h)
            h = down(h)
        for res in self.mid:
            h = res(h, cond)
        for res1, res2, up in self.up:
            h = torch.cat([h, skips.pop()], 1)
            h = up(res2(res1(h, cond), cond))
        return self.final_out(self.final(h)).transpose(1, 2)
