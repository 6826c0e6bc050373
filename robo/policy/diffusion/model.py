"""Diffusion Policy (Chi et al.): a 1-D conv U-Net denoises an action chunk.

Training: DDPM with `num_train_timesteps` steps on the configured beta schedule; the network
predicts the clean chunk (`prediction_type: sample`, the CPU default: on short runs it commits to
one mode where epsilon blends them) or the noise (`epsilon`, the paper's choice for long runs).
Inference: DDIM with `num_inference_steps` deterministic steps from Gaussian noise.
"""

from __future__ import annotations

import math

import torch

from robo.policy.noise import DDPMSchedule
from robo.policy.unet_policy import UNetChunkPolicy


class DiffusionPolicy(UNetChunkPolicy):
    name = "diffusion"

    def __init__(self, config, features, stats, *, load_pretrained: bool = True):
        super().__init__(config, features, stats, load_pretrained=load_pretrained)
        self.schedule = DDPMSchedule(config.num_train_timesteps, config.beta_schedule,
                                     config.beta_start, config.beta_end)
        self.plan = self.schedule.ddim_plan(config.num_inference_steps)

    def execution_changed(self) -> None:
        self.plan = self.schedule.ddim_plan(self.config.num_inference_steps)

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

    def progress(self, k):
        _, ab_t, _ = self.plan[k]
        return math.sqrt(ab_t) / (math.sqrt(ab_t) + math.sqrt(1 - ab_t))  # signal share of the sample

    def estimate(self, k, x, out):
        if self.config.prediction_type == "sample":
            return out
        _, ab_t, _ = self.plan[k]
        return (x - math.sqrt(1 - ab_t) * out) / math.sqrt(ab_t)

    def step_from_estimate(self, k, x, estimate):
        _, ab_t, ab_prev = self.plan[k]
        clip = self.config.clip_sample_range if self.config.clip_sample else None
        return self.schedule.ddim_step(x, estimate, ab_t, ab_prev, "sample", clip)
