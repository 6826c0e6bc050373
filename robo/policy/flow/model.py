"""flow: flow matching on the Diffusion Policy backbone (same U-Net, same conditioning).

The path from noise to actions is straight, x_tau = tau * a + (1 - tau) * eps, and the network
regresses its velocity a - eps (`prediction_type: velocity`), or the clean chunk a (`sample`, as
diffusion's CPU default), from which the velocity at x is (a - x) / (1 - tau). Training times follow
pi0: tau = s * (1 - Beta(1.5, 1)), which puts more weight on the noisy end. Inference integrates
from tau = 0 (noise) to 1 with `num_inference_steps` Euler steps; with `sample`, the last step
lands on the (optionally clipped) predicted chunk.
"""

from __future__ import annotations

import torch

from robo.policy.noise import flow_times
from robo.policy.unet_policy import UNetChunkPolicy


class FlowPolicy(UNetChunkPolicy):
    name = "flow"

    def loss(self, nobs, action, mask, batch):
        cfg = self.config
        cond = self.global_cond(nobs)
        noise = torch.randn_like(action)
        tau = flow_times(action.shape[0], cfg.time_beta_alpha, cfg.time_beta_beta, cfg.time_max, action.device)
        x = tau[:, None, None] * action + (1 - tau[:, None, None]) * noise
        pred = self.unet(x, tau * cfg.time_scale, cond)
        target = action if cfg.prediction_type == "sample" else action - noise
        loss = self.masked_mean((pred - target) ** 2, mask)
        return loss, {"mse": loss.detach()}

    def _clean(self, k, x, out):
        """The clean chunk the network's output points at from x at step k."""
        cfg = self.config
        if cfg.prediction_type == "velocity":
            return x + (1 - self.progress(k)) * out  # where the straight path ends
        return out.clamp(-cfg.clip_sample_range, cfg.clip_sample_range) if cfg.clip_sample else out

    def inference_times(self) -> list[float]:
        k = self.config.num_inference_steps
        return [i / k * self.config.time_scale for i in range(k)]

    def integrate_step(self, k, x, out):
        if self.config.prediction_type == "velocity":
            return x + out / self.config.num_inference_steps
        return self.step_from_estimate(k, x, self._clean(k, x, out))

    def progress(self, k):
        return k / self.config.num_inference_steps

    def estimate(self, k, x, out):
        return self._clean(k, x, out)

    def step_from_estimate(self, k, x, estimate):
        return x + (estimate - x) / ((1 - self.progress(k)) * self.config.num_inference_steps)
