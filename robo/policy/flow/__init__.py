"""flow: flow matching on the Diffusion Policy backbone (same U-Net and conditioning): a straight
noise-to-action path, a velocity target, pi0's time sampling and Euler integration.
"""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import param
from robo.policy.config import UNetChunkConfig


@dataclass
class FlowConfig(UNetChunkConfig):
    time_beta_alpha: float = param("training times tau = time_max * (1 - Beta(alpha, beta)): alpha", min=0.0)
    time_beta_beta: float = param("training times: beta of that Beta distribution", min=0.0)
    time_max: float = param("the largest training time s", min=0.0)
    time_scale: float = param("tau enters the sinusoidal time embedding as tau * time_scale")

    def build(self, features, stats, *, load_pretrained: bool = True):
        from robo.policy.flow.model import FlowPolicy

        return FlowPolicy(self, features, stats, load_pretrained=load_pretrained)


CONFIG = FlowConfig
