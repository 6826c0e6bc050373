"""diffusion: Diffusion Policy (Chi et al.), a 1-D conv U-Net with FiLM conditioning on the
observation window denoises the action chunk; DDPM training, DDIM sampling.
"""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import Invalid, param
from robo.policy.config import UNetChunkConfig


@dataclass
class DiffusionConfig(UNetChunkConfig):
    num_train_timesteps: int = param("DDPM steps in training", min=1)
    beta_schedule: str = param("noise schedule", choices=("squaredcos_cap_v2", "linear", "scaled_linear"))
    beta_start: float = param("first beta (linear schedules only)")
    beta_end: float = param("last beta (linear schedules only)")
    prediction_type: str = param("what the network predicts: the clean chunk (sample) or the noise (epsilon)",
                                 choices=("sample", "epsilon"))
    clip_sample: bool = param("clip the predicted clean chunk to [-clip_sample_range, clip_sample_range]")
    clip_sample_range: float = param("clip bound of the predicted clean chunk")

    def check(self) -> None:
        if self.num_inference_steps > self.num_train_timesteps:
            raise Invalid("num_inference_steps", f"must be at most num_train_timesteps={self.num_train_timesteps}")
        super().check()

    def build(self, features, stats, *, load_pretrained: bool = True):
        from robo.policy.diffusion.model import DiffusionPolicy

        return DiffusionPolicy(self, features, stats, load_pretrained=load_pretrained)


CONFIG = DiffusionConfig
