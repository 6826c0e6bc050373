"""Noise schedules written out (no diffusers): DDPM training, DDIM sampling, flow-matching times."""

from __future__ import annotations

import math

import torch

from robo.errors import RoboError


def make_betas(schedule: str, steps: int, beta_start: float = 1e-4, beta_end: float = 0.02) -> torch.Tensor:
    if schedule == "squaredcos_cap_v2":  # Nichol & Dhariwal's cosine schedule, betas capped at 0.999
        def alpha_bar(t: float) -> float:
            return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

        betas = [min(1 - alpha_bar((i + 1) / steps) / alpha_bar(i / steps), 0.999) for i in range(steps)]
        return torch.tensor(betas, dtype=torch.float64)
    if schedule == "linear":
        return torch.linspace(beta_start, beta_end, steps, dtype=torch.float64)
    if schedule == "scaled_linear":
        return torch.linspace(beta_start**0.5, beta_end**0.5, steps, dtype=torch.float64) ** 2
    raise RoboError(f"policy.beta_schedule: unknown '{schedule}' (squaredcos_cap_v2, linear, scaled_linear)")


class DDPMSchedule:
    """Forward noising q(x_t | x_0) and deterministic DDIM steps on a subset of the timesteps."""

    def __init__(self, steps: int, schedule: str, beta_start: float = 1e-4, beta_end: float = 0.02):
        self.steps = steps
        self.alphas_cumprod = torch.cumprod(1 - make_betas(schedule, steps, beta_start, beta_end), 0)

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        ab = self.alphas_cumprod.to(x0.device, torch.float32)[t].view(-1, *[1] * (x0.ndim - 1))
        return ab.sqrt() * x0 + (1 - ab).sqrt() * noise

    def ddim_plan(self, inference_steps: int) -> list[tuple[int, float, float]]:
        """[(t, alpha_bar_t, alpha_bar_prev)] for evenly spaced timesteps, noisiest first."""
        if not 1 <= inference_steps <= self.steps:
            raise RoboError(f"policy.num_inference_steps must be in 1..{self.steps}")
        stride = self.steps // inference_steps
        ts = [i * stride for i in range(inference_steps)][::-1]
        ab = self.alphas_cumprod.tolist()
        return [(t, ab[t], ab[t - stride] if t - stride >= 0 else 1.0) for t in ts]

    @staticmethod
    def ddim_step(x: torch.Tensor, model_out: torch.Tensor, ab_t: float, ab_prev: float, prediction: str,
                  clip: float | None) -> torch.Tensor:
        if prediction == "epsilon":
            x0 = (x - math.sqrt(1 - ab_t) * model_out) / math.sqrt(ab_t)
            eps = model_out
        else:  # the network predicts x_0
            x0 = model_out
            eps = (x - math.sqrt(ab_t) * x0) / math.sqrt(1 - ab_t)
        if clip is not None:
            x0 = x0.clamp(-clip, clip)
        return math.sqrt(ab_prev) * x0 + math.sqrt(1 - ab_prev) * eps


def flow_times(n: int, alpha: float, beta: float, s: float, device) -> torch.Tensor:
    """pi0-style flow-matching times tau = s * (1 - Beta(alpha, beta)): more weight on noisy tau."""
    dist = torch.distributions.Beta(torch.tensor(alpha, device=device), torch.tensor(beta, device=device))
    return s * (1 - dist.sample((n,)))
