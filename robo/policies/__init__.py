"""Policies behind one interface: bc, act, diffusion, flow (chosen by name, imported lazily).

    from robo.policies import make_policy
    policy = make_policy(cfg.policy, features, stats)   # features: LeRobot info.json features
"""

from __future__ import annotations

from typing import Any, Mapping

from robo.registry import Registry

POLICIES = Registry(
    "policy",
    {
        "bc": "robo.policies.bc:BCPolicy",
        "act": "robo.policies.act:ACTPolicy",
        "diffusion": "robo.policies.diffusion:DiffusionPolicy",
        "flow": "robo.policies.flow:FlowPolicy",
    },
)


def make_policy(cfg: Any, features: Mapping[str, Any], stats: Mapping[str, Any] | None,
                *, load_pretrained: bool = True):
    """Build the policy named by cfg.name from the dataset's features and normalisation stats."""
    from robo.policies.config import policy_config

    pcfg = policy_config(cfg)
    return POLICIES.get(pcfg.name)(pcfg, features, stats, load_pretrained=load_pretrained)


def delta_timestamps(cfg: Any, fps: float, features: Mapping[str, Any]) -> dict[str, list[float]]:
    """The loader's delta_timestamps for a policy config (dataclass, mapping or OmegaConf node)."""
    from robo.policies.config import policy_config

    return policy_config(cfg).delta_timestamps(fps, list(features))
