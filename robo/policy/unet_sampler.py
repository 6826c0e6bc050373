"""The fast inference path of `ConditionalUnet1D`: the same network, laid out for sampling.

Sampling runs the U-Net num_inference_steps times on one small chunk, where generic kernels and
per-module overhead dominate. `FastUNet(unet)` snapshots the weights once:

- all blocks' FiLM layers as one matrix: `films` gives every step's modulation in one pass;
- each convolution as an im2col gather plus one addmm with a contiguous (k * C_in, C_out)
  weight: at batch 1 about twice as fast on CPU as the conv kernel; time-major activations,
  as the gemm is then fastest for these shapes;
- the transposed convolution (kernel 4, stride 2) as a 3-tap conv whose 2 * C_out outputs are
  the even and odd steps: time-major, the interleaving is free.

Activations are flat time-major (B * L, C); conv inputs live in reused buffers whose row 0 stays
zero, for out-of-range taps to read. So an instance serves one caller at a time, and it is stale
once the weights change: build a new one then. Use it under torch.inference_mode().
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from robo.policy.unet import ConditionalUnet1D, ConvBlock, ResBlock, sinusoidal_embedding


def _snap(t: torch.Tensor) -> torch.Tensor:
    """A contiguous copy that does not share the module's storage."""
    return t.detach().clone(memory_format=torch.contiguous_format)


def _padded(rows: int, c: int, like: torch.Tensor) -> torch.Tensor:
    """A (1 + rows, C) conv input buffer; row 0 is never written, so it stays zero."""
    return like.new_zeros(1 + rows, c)


def _im2col_index(b: int, length: int, kernel: int, stride: int, pad: int, device) -> torch.Tensor:
    """Buffer rows (zero row, then B * L rows) that make up the (B * L_out * k) im2col rows."""
    l_out = (length + 2 * pad - kernel) // stride + 1
    pos = torch.arange(l_out, device=device)[:, None] * stride + torch.arange(kernel, device=device)[None] - pad
    rows = 1 + torch.arange(b, device=device)[:, None, None] * length + pos
    return torch.where((pos < 0) | (pos >= length), 0, rows).reshape(-1)


class _Conv:
    """A Conv1d as (k * C_in, C_out) weight + bias; upsampling uses the same form."""

    def __init__(self, weight: torch.Tensor, bias: torch.Tensor, kernel: int, stride: int, pad: int):
        self.weight, self.bias = weight, bias
        self.kernel, self.stride, self.pad = kernel, stride, pad
        self.index: dict = {}  # (B, L) -> im2col rows

    @classmethod
    def of(cls, conv: nn.Conv1d) -> _Conv:
        w = conv.weight  # (C_out, C_in, k) -> (k, C_in, C_out): rows tap-major, as im2col lays them
        return cls(_snap(w.permute(2, 1, 0).reshape(-1, w.shape[0])), _snap(conv.bias),
                   conv.kernel_size[0], conv.stride[0], conv.padding[0])

    @classmethod
    def upsampling(cls, up: nn.ConvTranspose1d) -> _Conv:
        # output 2j = h[j] w1 + h[j-1] w3, output 2j+1 = h[j] w2 + h[j+1] w0: taps (j-1, j, j+1)
        if (up.kernel_size[0], up.stride[0], up.padding[0]) != (4, 2, 1):
            raise ValueError("FastUNet upsamples with ConvTranspose1d(kernel 4, stride 2, padding 1) only")
        w = up.weight.detach()  # (C_in, C_out, 4)
        zero = torch.zeros_like(w[:, :, 0])
        weight = torch.cat([torch.cat([w[:, :, 3], zero], 1), torch.cat([w[:, :, 1], w[:, :, 2]], 1),
                            torch.cat([zero, w[:, :, 0]], 1)], 0)
        return cls(_snap(weight), _snap(up.bias.detach().repeat(2)), 3, 1, 1)

    def __call__(self, padded: torch.Tensor, b: int, length: int, out: torch.Tensor | None = None) -> torch.Tensor:
        """padded (1 + B * L, C_in) -> (B * L_out, weight columns)."""
        if self.kernel == 1:
            return torch.addmm(self.bias, padded[1:], self.weight, out=out)
        index = self.index.get((b, length))
        if index is None:
            index = self.index[(b, length)] = _im2col_index(b, length, self.kernel, self.stride, self.pad,
                                                            padded.device)
        cols = padded.index_select(0, index).view(-1, self.weight.shape[0])
        return torch.addmm(self.bias, cols, self.weight, out=out)


class _ConvNorm:
    """ConvBlock: conv -> GroupNorm -> mish."""

    def __init__(self, block: ConvBlock):
        self.conv = _Conv.of(block.conv)
        norm = block.norm
        self.weight, self.bias, self.groups, self.eps = _snap(norm.weight), _snap(norm.bias), norm.num_groups, norm.eps

    def __call__(self, padded: torch.Tensor, b: int, length: int) -> torch.Tensor:
        y = self.conv(padded, b, length)
        c = y.shape[1]
        # (B, L, C) seen as a channels-last (B, C, 1, L): GroupNorm reads it with no transposing copy
        x = y.view(b, length, c).transpose(1, 2).unsqueeze(2)
        y = torch.native_group_norm(x, self.weight, self.bias, b, c, length, self.groups, self.eps)[0]
        return F.mish(y.squeeze(2).transpose(1, 2).reshape(b * length, c), inplace=True)


class _Res:
    """ResBlock, given its FiLM (scale, bias) precomputed by FastUNet.films."""

    def __init__(self, block: ResBlock):
        self.block1, self.block2 = _ConvNorm(block.block1), _ConvNorm(block.block2)
        self.residual = None if isinstance(block.residual, nn.Identity) else _Conv.of(block.residual)
        self.channels = block.block1.conv.out_channels
        self.buffers: dict = {}  # B * L -> (block2's input, the output), both zero-row padded

    def __call__(self, padded: torch.Tensor, film: tuple[torch.Tensor, torch.Tensor], b: int,
                 length: int) -> torch.Tensor:
        """padded (1 + B * L, C_in) -> the block's own (1 + B * L, C) output buffer."""
        bufs = self.buffers.get(b * length)
        if bufs is None:
            bufs = self.buffers[b * length] = (_padded(b * length, self.channels, padded),
                                               _padded(b * length, self.channels, padded))
        mid, out = bufs
        h = self.block1(padded, b, length).view(b, length, -1)
        torch.addcmul(film[1], h, film[0], out=mid[1:].view(b, length, -1))  # straight into block2's input
        h = self.block2(mid, b, length)
        skip = padded[1:] if self.residual is None else self.residual(padded, b, length)
        torch.add(h, skip, out=out[1:])
        return out


class FastUNet:
    """Inference-only snapshot of a ConditionalUnet1D: `films` once per chunk, `denoise` per step."""

    def __init__(self, unet: ConditionalUnet1D):
        with torch.no_grad():
            first, _, last = unet.time_mlp
            self.time_mlp = [(_snap(first.weight.t()), _snap(first.bias)), (_snap(last.weight.t()), _snap(last.bias))]
            self.time_embed_dim = unet.time_embed_dim
            self.down = [(_Res(r1), _Res(r2), None if isinstance(d, nn.Identity) else _Conv.of(d))
                         for r1, r2, d in unet.down]
            self.mid = [_Res(r) for r in unet.mid]
            self.up = [(_Res(r1), _Res(r2), _Conv.upsampling(u)) for r1, r2, u in unet.up]
            self.final, self.final_out = _ConvNorm(unet.final), _Conv.of(unet.final_out)
            blocks = [m for m in unet.modules() if isinstance(m, ResBlock)]  # the order denoise uses them
            self.film_weight = _snap(torch.cat([b.film.weight for b in blocks], 0).t())
            self.film_bias = _snap(torch.cat([b.film.bias for b in blocks], 0))
            self.film_sizes = [c for b in blocks for c in (b.block1.conv.out_channels,) * 2]
        self._buffers: dict = {}

    def films(self, times: torch.Tensor, global_cond: torch.Tensor) -> list[list[tuple[torch.Tensor, torch.Tensor]]]:
        """times (K,), global_cond (B, D) -> per step, every block's (scale, bias), each (B, 1, C)."""
        k, b = len(times), global_cond.shape[0]
        (w1, b1), (w2, b2) = self.time_mlp
        emb = sinusoidal_embedding(times.repeat_interleave(b), self.time_embed_dim)
        emb = torch.addmm(b2, F.mish(torch.addmm(b1, emb, w1)), w2)
        cond = F.mish(torch.cat([emb, global_cond.repeat(k, 1)], -1))
        films = torch.addmm(self.film_bias, cond, self.film_weight).view(k, b, 1, -1)
        steps = [step.split(self.film_sizes, -1) for step in films.unbind(0)]
        return [list(zip(parts[0::2], parts[1::2], strict=False)) for parts in steps]

    def _buffer(self, key, rows: int, c: int, like: torch.Tensor) -> torch.Tensor:
        buf = self._buffers.get((key, rows))
        if buf is None:
            buf = self._buffers[(key, rows)] = _padded(rows, c, like)
        return buf

    def denoise(self, x: torch.Tensor, films: list[tuple[torch.Tensor, torch.Tensor]]) -> torch.Tensor:
        """x (B, H, A) -> (B, H, A), given one step's entry of `films`."""
        b, length, a = x.shape
        films = iter(films)
        h = self._buffer("x", b * length, a, x)
        h[1:].copy_(x.reshape(-1, a))
        skips = []
        for i, (res1, res2, down) in enumerate(self.down):
            h = res2(res1(h, next(films), b, length), next(films), b, length)
            skips.append(h)
            if down is not None:
                length_out = (length - 1) // 2 + 1
                out = self._buffer(("down", i), b * length_out, h.shape[1], h)
                down(h, b, length, out=out[1:])
                h, length = out, length_out
        for res in self.mid:
            h = res(h, next(films), b, length)
        for i, (res1, res2, up) in enumerate(self.up):
            skip = skips.pop()
            cat = self._buffer(("cat", i), b * length, h.shape[1] + skip.shape[1], h)
            torch.cat([h[1:], skip[1:]], 1, out=cat[1:])
            h = res2(res1(cat, next(films), b, length), next(films), b, length)
            out = self._buffer(("up", i), 2 * b * length, h.shape[1], h)
            up(h, b, length, out=out[1:].view(b * length, -1))  # (B * L, 2C) is (B * 2L, C), interleaved
            h, length = out, 2 * length
        y = self.final(h, b, length)
        return torch.addmm(self.final_out.bias, y, self.final_out.weight).view(b, length, a)
