"""flow: flow matching on the Diffusion Policy backbone (same U-Net, same conditioning).

The path from noise to actions is straight, x_tau = tau * a + (1 - tau) * eps, and the network
regresses its velocity a - eps. Training times follow pi0: tau = s * (1 - Beta(1.5, 1)), which
puts more weight on the noisy end. Inference integrates from tau = 0 (noise) to 1 with
`num_inference_steps` Euler steps.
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
        loss = self.masked_mean((pred - (action - noise)) ** 2, mask)
        return loss, {"mse": loss.detach()}

    def inference_times(self) -> list[float]:
        k = self.config.num_inference_steps
        return [i / k * self.config.time_scale for i in range(k)]

    def integrate_step(self, k, x, out):
        return x + out / self.config.num_inference_steps

    def progress(self, k):
        return k / self.config.num_inference_steps

    def estimate(self, k, x, out):
        return x + (1 - self.progress(k)) * out  # where the straight path ends

    def step_from_estimate(self, k, x, estimate):
        return x + (estimate - x) / ((1 - self.progress(k)) * self.config.num_inference_steps)
