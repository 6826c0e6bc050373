"""act: Action Chunking with Transformers (Zhao et al.), a conditional VAE over action chunks.

The encoder over the chunk runs in training only; at inference the style variable z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from robo.config.schema import Invalid, param
from robo.policy.config import PolicyConfig


@dataclass
class ACTConfig(PolicyConfig):
    task_words_supported = False
    dim_model: int = param("transformer width", min=1)
    n_heads: int = param("attention heads", min=1)
    dim_feedforward: int = param("feed-forward width", min=1)
    n_encoder_layers: int = param("encoder layers over [z, state, image tokens]", min=1)
    n_decoder_layers: int = param("decoder layers (the chunk queries attend to the encoder)", min=1)
    n_vae_encoder_layers: int = param("layers of the posterior encoder over [CLS, state, actions]", min=1)
    latent_dim: int = param("size of the style variable z", min=1)
    use_vae: bool = param("false: plain transformer regression with z = 0")
    kl_weight: float = param("weight of the KL term next to the L1 reconstruction", min=0.0)
    dropout: float = param("transformer dropout", min=0.0)
    temporal_ensemble_coeff: Optional[float] = param("e.g. 0.01: predict every step and average the "
                                                     "overlapping chunks (needs n_action_steps: 1); null: off")

    def check(self) -> None:
        if self.n_obs_steps != 1:
            raise Invalid("n_obs_steps", "must be 1 for act (it reads the current frame)")
        if self.dim_model % self.n_heads:
            raise Invalid("dim_model", f"must be a multiple of n_heads={self.n_heads}")
        if self.temporal_ensemble_coeff is not None and self.n_action_steps != 1:
            raise Invalid("temporal_ensemble_coeff", "needs n_action_steps=1 (a chunk predicted every step)")
        super().check()

    def build(self, features, stats, *, load_pretrained: bool = True):
        from robo.policy.act.model import ACTPolicy

        return ACTPolicy(self, features, stats, load_pretrained=load_pretrained)


CONFIG = ACTConfig
