"""Small policy configs and feature/stat tables shared by the policy tests."""

from __future__ import annotations

import numpy as np

from robo.policy.config import POLICY_SCHEMAS, VisionConfig

NAMES = ["bc", "act", "diffusion", "flow"]
TINY_VISION = VisionConfig(channels=[8, 16], keypoints=8, feature_dim=16)


def tiny_config(name: str, **overrides):
    """Each policy at a size that trains in seconds on one core."""
    base = {
        "bc": dict(hidden_dims=[64, 64], horizon=8, n_action_steps=4),
        "act": dict(dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1, n_vae_encoder_layers=1,
                    latent_dim=8, horizon=8, n_action_steps=4, dropout=0.0),
        "diffusion": dict(down_dims=[16, 32], time_embed_dim=16, horizon=8, n_action_steps=4),
        "flow": dict(down_dims=[16, 32], time_embed_dim=16, horizon=8, n_action_steps=4),
    }[name]
    base["vision"] = TINY_VISION
    base.update(overrides)
    return POLICY_SCHEMAS[name](**base)


def table_stats(features: dict) -> dict:
    out = {}
    for key, ft in features.items():
        shape = (3, 1, 1) if key.startswith("observation.images.") else tuple(ft["shape"])
        out[key] = {"mean": np.zeros(shape), "std": np.ones(shape), "min": -np.ones(shape), "max": np.ones(shape)}
    return out

