"""Policies, one package each (`robo/policy/<name>/`), chosen by name and imported lazily.

    from robo.policy import make_policy
    policy = make_policy(cfg.policy, features, stats)   # features: LeRobot info.json features

Each package's `__init__.py` holds its schema (light) whose `build()` imports its model module;
shared parts live beside them: `base` (the Policy interface), `config`, `vision`, `normalize`,
`noise`, `unet` (the reference U-Net), `unet_sampler` (its fast inference path), `unet_policy`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from robo.registry import Registry

POLICIES = Registry("policy", __name__)


def make_policy(cfg: Any, features: Mapping[str, Any], stats: Mapping[str, Any] | None,
                *, load_pretrained: bool = True):
    """Build the policy named by cfg.name (a validated node, schema instance or plain mapping)."""
    from robo.policy.config import policy_config

    return policy_config(cfg).build(features, stats, load_pretrained=load_pretrained)
