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
    prediction_type: str = param("what the network predicts: the velocity a - eps (pi0's), or the clean chunk "
                                 "a (sample), whose velocity at x is (a - x) / (1 - tau)",
                                 choices=("velocity", "sample"))
    clip_sample: bool = param("sample only: clip the predicted clean chunk to [-clip_sample_range, "
                              "clip_sample_range] (the last Euler step lands on it)")
    clip_sample_range: float = param("clip bound of the predicted clean chunk", min=0.0)

    def build(self, features, stats, *, load_pretrained: bool = True):
        from robo.policy.flow.model import FlowPolicy

        return FlowPolicy(self, features, stats, load_pretrained=load_pretrained)


CONFIG = FlowConfig
