"""1-D temporal conv U-Net with FiLM conditioning (the Diffusion Policy backbone).

Each residual block is modulated by a per-channel scale and bias computed from the conditioning
vector [time embedding, observation features]. The modulation is split out (`films`) so that at
inference it is computed once for all denoising steps in one batched pass, instead of re-running
the conditioning MLPs at every step.

Activations are indexed time-major, (B, L, C). At inference each convolution is an im2col gather
plus one addmm (see conv_tl), with cached weight layouts and reused zero-padded buffers: at
batch 1 and the short lengths of an action chunk this is about twice as fast on CPU as the
generic convolution kernel. The parameters are plain
nn.Conv1d / nn.GroupNorm modules, so the state dict has the usual layout.
"""

from __future__ import annotations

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


def _im2col_index(length: int, kernel: int, stride: int, pad: int, device) -> torch.Tensor:
    """Rows of [zero row, h] that make up the (L_out * k) im2col rows; out-of-range taps read row 0."""
    l_out = (length + 2 * pad - kernel) // stride + 1
    pos = torch.arange(l_out, device=device)[:, None] * stride + torch.arange(kernel, device=device)[None] - pad
    return torch.where((pos < 0) | (pos >= length), 0, pos + 1).reshape(-1)


def _weight_t(conv: nn.Module, cache: dict) -> torch.Tensor:
    """(k * C_in, C_out): the weight tap-major and transposed for addmm, rebuilt when it changes."""
    w = conv.weight  # (cout, cin, k)
    key = (w._version, w.data_ptr())
    hit = cache.get(id(conv))
    if hit is None or hit[0] != key:
        hit = cache[id(conv)] = (key, w.detach().permute(0, 2, 1).reshape(w.shape[0], -1).t())
    return hit[1]


def padded_buffer(cache: dict, owner: nn.Module, b: int, length: int, c: int, like: torch.Tensor) -> torch.Tensor:
    """A reusable (B, 1 + L, C) buffer whose row 0 stays zero: conv inputs written into rows 1.."""
    key = ("buffer", id(owner), b, length, c, like.dtype, like.device)
    buf = cache.get(key)
    if buf is None:
        buf = cache[key] = like.new_zeros(b, 1 + length, c)
    return buf


def conv_tl(h: torch.Tensor, conv: nn.Conv1d | nn.Module, cache: dict | None = None,
            padded: torch.Tensor | None = None) -> torch.Tensor:
    """Conv1d on time-major (B, L, C) input.

    Training (no `cache`): the native convolution on the channel-first memory underneath (the
    transposes are views), which is the fastest with large batches and their backward pass.
    Inference (`cache`): im2col by one index_select over [zero row, h] and one addmm with the weight
    re-laid out once as (k * C_in, C_out) tap-major; at batch 1 this is about twice as fast as the
    native kernel. `padded` is [zero row, h] when the caller already wrote h into such a buffer.
    """
    w = conv.weight  # (cout, cin, k)
    k, stride, pad = conv.kernel_size[0], conv.stride[0], conv.padding[0]
    if cache is None:
        return F.conv1d(h.transpose(1, 2), w, conv.bias, stride, pad).transpose(1, 2)
    b, length, c = h.shape
    if k == 1:
        return torch.addmm(conv.bias, h.reshape(b * length, c), w[:, :, 0].t()).view(b, length, -1)
    index = cache.get(("index", length, k, stride, pad, h.device))
    if index is None:
        index = cache[("index", length, k, stride, pad, h.device)] = _im2col_index(length, k, stride, pad, h.device)
    if padded is None:
        padded = padded_buffer(cache, conv, b, length, c, h)
        padded[:, 1:].copy_(h)
    cols = padded.index_select(1, index).view(-1, k * c)
    return torch.addmm(conv.bias, cols, _weight_t(conv, cache)).view(b, -1, w.shape[0])


def group_norm_tl(h: torch.Tensor, gn: nn.GroupNorm) -> torch.Tensor:
    """GroupNorm over channels of (B, L, C) (on the channel-first memory underneath)."""
    x = h.transpose(1, 2)
    if torch.is_inference_mode_enabled():  # skip the Python/dispatch wrapper: ~25 calls per step
        b, c, length = x.shape
        return torch.native_group_norm(x.contiguous(), gn.weight, gn.bias, b, c, length, gn.num_groups,
                                       gn.eps)[0].transpose(1, 2)
    return F.group_norm(x, gn.num_groups, gn.weight, gn.bias, gn.eps).transpose(1, 2)


def upsample_tl(h: torch.Tensor, conv: nn.ConvTranspose1d, cache: dict | None = None) -> torch.Tensor:
    """ConvTranspose1d(kernel 4, stride 2, padding 1) on (B, L, C) -> (B, 2L, C).

    Inference: one matmul gives every input step's contribution to each of the 4 taps; output
    2j gets taps 1 (from j) and 3 (from j - 1), output 2j + 1 taps 2 (from j) and 0 (from j + 1).
    """
    if cache is None:
        return F.conv_transpose1d(h.transpose(1, 2), conv.weight, conv.bias, 2, 1).transpose(1, 2)
    w = conv.weight  # (cin, cout, 4)
    key = (w._version, w.data_ptr())
    hit = cache.get(("up", id(conv)))
    if hit is None or hit[0] != key:
        hit = cache[("up", id(conv))] = (key, w.detach().permute(0, 2, 1).reshape(w.shape[0], -1).contiguous())
    b, length, _ = h.shape
    z = torch.matmul(h, hit[1]).view(b, length, 4, -1)
    even = z[:, :, 1].clone()
    even[:, 1:] += z[:, :-1, 3]
    odd = z[:, :, 2].clone()
    odd[:, :-1] += z[:, 1:, 0]
    return torch.stack([even, odd], 2).view(b, 2 * length, -1) + conv.bias


def mish(x: torch.Tensor) -> torch.Tensor:
    # PyTorch's fused mish has a slow CPU backward; the composite form trains ~1.5x faster
    return x * torch.tanh(F.softplus(x)) if torch.is_grad_enabled() else F.mish(x)


class ConvBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish on (B, L, C)."""

    def __init__(self, cin: int, cout: int, kernel: int, groups: int):
        super().__init__()
        self.conv = nn.Conv1d(cin, cout, kernel, padding=kernel // 2)
        self.norm = nn.GroupNorm(groups, cout)

    def forward(self, h: torch.Tensor, cache: dict | None = None, padded: torch.Tensor | None = None) -> torch.Tensor:
        return mish(group_norm_tl(conv_tl(h, self.conv, cache, padded), self.norm))


class ResBlock(nn.Module):
    def __init__(self, cin: int, cout: int, cond_dim: int, kernel: int, groups: int):
        super().__init__()
        self.block1 = ConvBlock(cin, cout, kernel, groups)
        self.block2 = ConvBlock(cout, cout, kernel, groups)
        self.film = nn.Linear(cond_dim, 2 * cout)  # applied to mish(cond)
        self.residual = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()
        self.channels = cout

    def forward(self, x: torch.Tensor, film: torch.Tensor | tuple, cache: dict | None = None) -> torch.Tensor:
        h = self.block1(x, cache)  # (B, L, C)
        if isinstance(film, tuple):  # (scale, bias) already split, each (B, 1, C)
            scale, bias = film
        else:
            scale, bias = film[:, None, : self.channels], film[:, None, self.channels :]
        if cache is None:
            h = self.block2(torch.addcmul(bias, h, scale))
        else:  # inference: FiLM writes straight into the zero-padded input buffer of the next conv
            buf = padded_buffer(cache, self, h.shape[0], h.shape[1], h.shape[2], h)
            inner = torch.addcmul(bias, h, scale, out=buf[:, 1:])
            h = self.block2(inner, cache, buf)
        skip = x if isinstance(self.residual, nn.Identity) else conv_tl(x, self.residual, cache)
        return h + skip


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
        for i, (cin, cout) in enumerate(zip(dims[:-1], dims[1:])):
            last = i == len(down_dims) - 1
            self.down.append(nn.ModuleList([
                ResBlock(cin, cout, cond, kernel, groups), ResBlock(cout, cout, cond, kernel, groups),
                nn.Identity() if last else nn.Conv1d(cout, cout, 3, 2, 1),
            ]))
        mid = down_dims[-1]
        self.mid = nn.ModuleList([ResBlock(mid, mid, cond, kernel, groups) for _ in range(2)])
        self.up = nn.ModuleList()
        pairs = list(zip(dims[1:-1], dims[2:]))[::-1]
        for cout, cin in pairs:  # every up level upsamples; the first level's skip is unused
            self.up.append(nn.ModuleList([
                ResBlock(2 * cin, cout, cond, kernel, groups), ResBlock(cout, cout, cond, kernel, groups),
                nn.ConvTranspose1d(cout, cout, 4, 2, 1),
            ]))
        self.final = ConvBlock(down_dims[0], down_dims[0], kernel, groups)
        self.final_out = nn.Conv1d(down_dims[0], action_dim, 1)
        self.res_blocks = [m for m in self.modules() if isinstance(m, ResBlock)]  # forward order
        self.downsampling = 2 ** (len(down_dims) - 1)
        self._cache: dict = {}  # inference-only weight layouts (see conv_tl)

    def cond_embedding(self, t: torch.Tensor, global_cond: torch.Tensor) -> torch.Tensor:
        """mish([time embedding, obs features]): the input of every block's FiLM layer."""
        emb = self.time_mlp(sinusoidal_embedding(t, self.time_embed_dim))
        return mish(torch.cat([emb, global_cond], -1))

    def films(self, cond: torch.Tensor) -> torch.Tensor:
        """(N, sum of 2*channels): every block's scale and bias, in one matmul."""
        layers = [b.film for b in self.res_blocks]
        if not torch.is_inference_mode_enabled():
            weight = torch.cat([m.weight for m in layers], 0)
            bias = torch.cat([m.bias for m in layers], 0)
        else:  # inference: the concatenation is cached until a weight changes
            key = tuple((m.weight._version, m.weight.data_ptr(), m.bias._version) for m in layers)
            hit = self._cache.get("films")
            if hit is None or hit[0] != key:
                hit = self._cache["films"] = (key, torch.cat([m.weight for m in layers], 0).detach(),
                                              torch.cat([m.bias for m in layers], 0).detach())
            weight, bias = hit[1], hit[2]
        return nn.functional.linear(cond, weight, bias)

    def split_films(self, films: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(..., B, total) -> per block (scale, bias), each (..., B, 1, C): done once per chunk."""
        out = []
        for part, block in zip(films.split([2 * b.channels for b in self.res_blocks], -1), self.res_blocks):
            part = part.unsqueeze(-2)
            out.append((part[..., : block.channels], part[..., block.channels :]))
        return out

    def denoise(self, x: torch.Tensor, films: torch.Tensor | list) -> torch.Tensor:
        """x (B, H, A) -> (B, H, A) given each block's modulation: the (B, total) output of
        `films`, or the per-block (scale, bias) pairs of `split_films` (the inference path, which
        reuses buffers: one predict call at a time per policy instance)."""
        cache = None
        if isinstance(films, list):
            # the cached layouts and buffers are inference tensors: only used in inference mode
            parts = iter(films)
            cache = self._cache if torch.is_inference_mode_enabled() else None
        else:
            parts = iter(films.split([2 * b.channels for b in self.res_blocks], -1))
        h = x
        skips = []
        for res1, res2, down in self.down:
            h = res2(res1(h, next(parts), cache), next(parts), cache)
            skips.append(h)
            if not isinstance(down, nn.Identity):
                h = conv_tl(h, down, cache)
        for res in self.mid:
            h = res(h, next(parts), cache)
        for res1, res2, up in self.up:
            h = torch.cat([h, skips.pop()], -1)
            h = upsample_tl(res2(res1(h, next(parts), cache), next(parts), cache), up, cache)
        return conv_tl(self.final(h, cache), self.final_out, cache)

    def forward(self, x: torch.Tensor, t: torch.Tensor, global_cond: torch.Tensor) -> torch.Tensor:
        return self.denoise(x, self.films(self.cond_embedding(t, global_cond)))
