"""diffusion: Diffusion Policy (Chi et al.) — a 1-D conv U-Net denoises an action chunk.

Training: DDPM with `num_train_timesteps` steps on a squared-cosine schedule, the network
predicting the noise (epsilon). Inference: DDIM with `num_inference_steps` deterministic steps from
Gaussian noise. The chunk spans `horizon` steps starting at the oldest observation frame; the
actions from the current frame on are returned, and `n_action_steps` of them are executed.
"""

from __future__ import annotations

import torch

from robo.policy.base import Policy
from robo.policy.noise import DDPMSchedule
from robo.policy.unet import ConditionalUnet1D
from robo.errors import RoboError


class UNetChunkPolicy(Policy):
    """Shared by diffusion and flow: observation encoder + U-Net over the action chunk."""

    def __init__(self, config, features, stats, *, load_pretrained: bool = True):
        super().__init__(config, features, stats, load_pretrained=load_pretrained)
        self.unet = ConditionalUnet1D(
            self.action_dim, config.n_obs_steps * self.obs_feature_dim, list(config.down_dims),
            config.kernel_size, config.n_groups, config.time_embed_dim,
        )
        if config.horizon % self.unet.downsampling:
            raise RoboError(
                f"policy.horizon={config.horizon} must be a multiple of {self.unet.downsampling} "
                f"(2 ** (len(policy.down_dims) - 1))"
            )

    @property
    def chunk_length(self) -> int:
        return self.config.horizon - self.config.n_obs_steps + 1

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


class DiffusionPolicy(UNetChunkPolicy):
    name = "diffusion"

    def __init__(self, config, features, stats, *, load_pretrained: bool = True):
        super().__init__(config, features, stats, load_pretrained=load_pretrained)
        if config.prediction_type not in ("epsilon", "sample"):
            raise RoboError(f"policy.prediction_type: unknown '{config.prediction_type}' (epsilon or sample)")
        self.schedule = DDPMSchedule(config.num_train_timesteps, config.beta_schedule,
                                     config.beta_start, config.beta_end)
        self.plan = self.schedule.ddim_plan(config.num_inference_steps)

    def loss(self, nobs, action, mask, batch):
        cond = self.global_cond(nobs)
        noise = torch.randn_like(action)
        t = torch.randint(0, self.config.num_train_timesteps, (action.shape[0],), device=action.device)
        pred = self.unet(self.schedule.add_noise(action, noise, t), t, cond)
        target = noise if self.config.prediction_type == "epsilon" else action
        loss = self.masked_mean((pred - target) ** 2, mask)
        return loss, {"mse": loss.detach()}

    def inference_times(self) -> list[float]:
        return [float(t) for t, _, _ in self.plan]

    def integrate_step(self, k, x, out):
        _, ab_t, ab_prev = self.plan[k]
        clip = self.config.clip_sample_range if self.config.clip_sample else None
        return self.schedule.ddim_step(x, out, ab_t, ab_prev, self.config.prediction_type, clip)
