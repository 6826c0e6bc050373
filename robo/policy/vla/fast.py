"""The action expert's inference path: the same arithmetic as `VLAPolicy.velocity_of` (the
reference, which training runs), with what does not change across the Euler steps computed once
per chunk: each layer's cross-attention keys and values of the prefix, and every step's time
features. Layers run as plain tensor ops, without nn.MultiheadAttention's per-call dispatch.
tests/policy/test_vla.py checks that both give the same velocities.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from robo.policy.vla.model import time_embedding


def _heads(x: torch.Tensor, h: int) -> torch.Tensor:
    b, n, d = x.shape
    return x.view(b, n, h, d // h).transpose(1, 2)


def _merge(x: torch.Tensor) -> torch.Tensor:
    b, h, n, dh = x.shape
    return x.transpose(1, 2).reshape(b, n, h * dh)


class ExpertCache:
    """Velocities for one chunk: `velocity(x, i)` is `velocity_of(x, times[i], prefix, pad)`."""

    def __init__(self, policy, prefix: torch.Tensor, pad: torch.Tensor, times: list[float]):
        self.p, self.h = policy, policy.config.n_heads
        d = policy.config.dim_model
        tau = torch.tensor(times, dtype=prefix.dtype, device=prefix.device)
        self.time = policy.time_in(time_embedding(tau, d))  # (k, d)
        self.mask = (~pad)[:, None, None, :]  # (B, 1, 1, P): True where a query may attend
        self.memory = []
        for layer in policy.expert.layers:
            w, bias = layer.multihead_attn.in_proj_weight, layer.multihead_attn.in_proj_bias
            k, v = F.linear(prefix, w[d:], bias[d:]).chunk(2, -1)
            self.memory.append((_heads(k, self.h), _heads(v, self.h)))

    def velocity(self, x: torch.Tensor, i: int) -> torch.Tensor:
        p, h = self.p, self.h
        d = p.config.dim_model
        z = p.action_in(x) + p.action_pos[:, : x.shape[1]] + self.time[i]
        for layer, (mk, mv) in zip(p.expert.layers, self.memory, strict=True):
            sa = layer.self_attn
            q, k, v = F.linear(layer.norm1(z), sa.in_proj_weight, sa.in_proj_bias).chunk(3, -1)
            a = F.scaled_dot_product_attention(_heads(q, h), _heads(k, h), _heads(v, h), is_causal=True)
            z = z + sa.out_proj(_merge(a))
            ca = layer.multihead_attn
            q = F.linear(layer.norm2(z), ca.in_proj_weight[:d], ca.in_proj_bias[:d])
            a = F.scaled_dot_product_attention(_heads(q, h), mk, mv, attn_mask=self.mask)
            z = z + ca.out_proj(_merge(a))
            z = z + layer.linear2(F.gelu(layer.linear1(layer.norm3(z))))
        return p.velocity(p.expert_norm(z))
