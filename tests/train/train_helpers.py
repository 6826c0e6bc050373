"""Tiny policy configs for the training tests."""

from __future__ import annotations

from robo.policy.config import POLICY_SCHEMAS, VisionConfig

TINY = {
    "bc": dict(hidden_dims=[32], horizon=8, n_action_steps=4),
    "act": dict(dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1, n_vae_encoder_layers=1,
                latent_dim=8, horizon=8, n_action_steps=4, dropout=0.1),  # dropout: RNG state on resume
    "diffusion": dict(down_dims=[16, 32], time_embed_dim=16, horizon=8, n_action_steps=4),
    "flow": dict(down_dims=[16, 32], time_embed_dim=16, horizon=8, n_action_steps=4),
}


def tiny(name: str, **kw):
    return POLICY_SCHEMAS[name](**{**TINY[name], "vision": VisionConfig(channels=[8, 16], keypoints=4,
                                                                      feature_dim=8), **kw})

