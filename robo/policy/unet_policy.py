"""Shared by diffusion and flow: the observation encoder and a U-Net over the action chunk.

The chunk spans `horizon` steps from the oldest observation frame; predictions return the
actions from the current frame on. A subclass says how training corrupts the chunk (`loss`)
and how inference walks from noise to actions (`inference_times`, `integrate_step`).

Training runs the reference U-Net; sampling runs a `FastUNet` snapshot of it, built on the first
prediction and dropped whenever the weights may change (training mode, load_state_dict, moves).
"""

from __future__ import annotations

import torch

from robo.policy.base import Policy
from robo.policy.unet import ConditionalUnet1D
from robo.policy.unet_sampler import FastUNet


class UNetChunkPolicy(Policy):
    def __init__(self, config, features, stats, *, load_pretrained: bool = True):
        super().__init__(config, features, stats, load_pretrained=load_pretrained)
        self.unet = ConditionalUnet1D(
            self.action_dim, config.n_obs_steps * self.obs_feature_dim, list(config.down_dims),
            config.kernel_size, config.n_groups, config.time_embed_dim,
        )
        self._sampler: FastUNet | None = None

    # a stale snapshot would sample with old weights: drop it whenever they may change
    def train(self, mode: bool = True):
        if mode:
            self._sampler = None
        return super().train(mode)

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        self._sampler = None
        return super().load_state_dict(state_dict, strict, assign)

    def _apply(self, fn, *args, **kwargs):
        self._sampler = None
        return super()._apply(fn, *args, **kwargs)

    def global_cond(self, nobs) -> torch.Tensor:
        return self.encode_obs(nobs).flatten(1)

    def inference_times(self) -> list[float]:
        raise NotImplementedError

    def integrate_step(self, k: int, x: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def predict_normalized(self, nobs, batch, generator):
        cond = self.global_cond(nobs)
        b = cond.shape[0]
        x = torch.randn((b, self.config.horizon, self.action_dim), generator=generator, device=cond.device)
        times = torch.tensor(self.inference_times(), device=cond.device)
        if self._sampler is None:
            self._sampler = FastUNet(self.unet)
        for i, films in enumerate(self._sampler.films(times, cond)):
            x = self.integrate_step(i, x, self._sampler.denoise(x, films))
        return x[:, self.config.n_obs_steps - 1:]
