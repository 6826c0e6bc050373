"""Real-time chunking (Black et al.): the weights that pull a new chunk towards the actions still
queued from the previous one. Shared by the chunk policies that support `deploy.rtc`."""

from __future__ import annotations

import math

import torch


def soft_mask(n: int, delay: int, horizon: int, offset: int = 0, device=None) -> torch.Tensor:
    """(1, horizon, 1) weights over a chunk whose step `offset` is now, for `n` queued actions:
    1 for the `delay` actions executed while the chunk is computed (frozen), then Black et al.'s
    c (e^c - 1) / (e - 1) with c from 1 down to 0 over the rest of the queue; 0 past it."""
    w = torch.zeros(horizon, device=device)
    for j in range(min(n, horizon - offset)):
        c = 1.0 if j < delay else (n - j) / (n - delay + 1)
        w[offset + j] = c * (math.e ** c - 1) / (math.e - 1)
    return w[None, :, None]
