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
from robo.policy.rtc import soft_mask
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

    def estimate(self, k: int, x: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        """The final chunk the step-k sample and network output point to (normalised)."""
        raise NotImplementedError

    def step_from_estimate(self, k: int, x: torch.Tensor, estimate: torch.Tensor) -> torch.Tensor:
        """Integration step k written through the final-chunk estimate (what guidance corrects)."""
        raise NotImplementedError

    def progress(self, k: int) -> float:
        """How far step k is from noise (0) to the chunk (1): sets the guidance weight."""
        raise NotImplementedError

    def predict_guided(self, obs, prefix: torch.Tensor, delay: int, generator: torch.Generator | None = None,
                       guidance: str = "estimate", max_guidance: float = 5.0) -> torch.Tensor:
        """Real-time chunking (Black et al. 2025): a chunk continuing the `prefix` of actions already
        queued ((B, n, A), from the current step on). Its first `delay` actions, executed before this
        chunk can arrive, are frozen to the prefix; the rest of the prefix guides sampling with
        weights decaying to 0, so the chunk boundary does not jump. Returns (B, chunk_length, A).

        guidance "gradient" is the paper's pseudo-inverse guidance: a vector-Jacobian product
        through the reference U-Net at every step (about 4x plain sampling on a CPU). "estimate"
        takes that Jacobian as the identity: each step's clean-chunk estimate is pulled towards the
        prefix by the same weights, on the fast sampler, at the cost of plain sampling."""
        if guidance not in ("estimate", "gradient"):
            raise ValueError(f"guidance {guidance!r}: use estimate or gradient")
        was_training = self.training
        self.eval()
        try:
            with torch.no_grad():
                nobs = self.normalize_obs(obs)
                cond = self.global_cond(nobs)
            prefix = prefix.to(cond.device).float()
            target, weights = self._guide(self.normalizer.normalize("action", prefix), delay)
            b = cond.shape[0]
            x = torch.randn((b, self.config.horizon, self.action_dim), generator=generator, device=cond.device)
            if guidance == "estimate":
                x = self._estimate_guided(x, cond, target, weights)
            else:
                x = self._gradient_guided(x, cond, target, weights, max_guidance)
            chunk = self.normalizer.unnormalize("action", x[:, self.config.n_obs_steps - 1:])
            frozen = min(delay, prefix.shape[1], chunk.shape[1])
            chunk[:, :frozen] = prefix[:, :frozen]
            return chunk
        finally:
            self.train(was_training)

    def _estimate_guided(self, x, cond, target, weights):
        if self._sampler is None:
            self._sampler = FastUNet(self.unet)
        times = torch.tensor(self.inference_times(), device=cond.device)
        with torch.inference_mode():
            for k, films in enumerate(self._sampler.films(times, cond)):
                estimate = self.estimate(k, x, self._sampler.denoise(x, films))
                x = self.step_from_estimate(k, x, estimate + weights * (target - estimate))
        return x.clone()

    def _gradient_guided(self, x, cond, target, weights, max_guidance):
        b = cond.shape[0]
        for k, t in enumerate(self.inference_times()):
            x = x.detach().requires_grad_(True)
            with torch.enable_grad():
                estimate = self.estimate(k, x, self.unet(x, torch.full((b,), t, device=x.device), cond))
                (grad,) = torch.autograd.grad(estimate, x, (target - estimate.detach()) * weights)
            tau = min(max(self.progress(k), 1e-3), 1 - 1e-3)
            r2 = (1 - tau) ** 2 / (tau**2 + (1 - tau) ** 2)
            beta = min(max_guidance, (1 - tau) / (tau * r2))
            with torch.no_grad():
                x = self.step_from_estimate(k, x.detach(), estimate.detach() + beta * grad)
        return x.detach()

    def _guide(self, prefix: torch.Tensor, delay: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The prefix laid over the internal chunk (which starts n_obs_steps - 1 before now) and its
        weights: 1 for the frozen `delay` actions, then decaying exponentially to 0 at its end."""
        b, n, a = prefix.shape
        offset = self.config.n_obs_steps - 1
        n = min(n, self.config.horizon - offset)
        target = torch.zeros(b, self.config.horizon, a, device=prefix.device)
        target[:, offset:offset + n] = prefix[:, :n]
        return target, soft_mask(n, delay, self.config.horizon, offset, prefix.device)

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
