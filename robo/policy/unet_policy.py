"""Shared by diffusion and flow: the observation encoder and a U-Net over the action chunk.

The chunk spans `horizon` steps from the oldest observation frame; predictions return the
actions from the current frame on. A subclass says how training corrupts the chunk (`loss`)
and how inference walks from noise to actions (`inference_times`, `integrate_step`).
"""

from __future__ import annotations

import torch

from robo.policy.base import Policy
from robo.policy.unet import ConditionalUnet1D


class UNetChunkPolicy(Policy):
    def __init__(self, config, features, stats, *, load_pretrained: bool = True):
        super().__init__(config, features, stats, load_pretrained=load_pretrained)
        self.unet = ConditionalUnet1D(
            self.action_dim, config.n_obs_steps * self.obs_feature_dim, list(config.down_dims),
            config.kernel_size, config.n_groups, config.time_embed_dim,
        )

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
        k = len(times)
        # the FiLM modulation of every step at once: the conditioning MLPs run once per chunk
        films = self.unet.films(self.unet.cond_embedding(times.repeat_interleave(b), cond.repeat(k, 1)))
        per_block = self.unet.split_films(films.view(k, b, -1))
        for i in range(k):
            x = self.integrate_step(i, x, self.unet.denoise(x, [(s[i], t[i]) for s, t in per_block]))
        return x[:, self.config.n_obs_steps - 1:]
