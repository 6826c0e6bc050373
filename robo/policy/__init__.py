"""Policies behind one interface: bc, act, diffusion, flow (chosen by name, imported lazily).

    from robo.policy import make_policy
    policy = make_policy(cfg.policy, features, stats)   # features: LeRobot info.json features
"""

from __future__ import annotations

from typing import Any, Mapping

from robo.registry import Registry

POLICIES = Registry(
    "policy",
    {
        "bc": "robo.policy.bc:BCPolicy",
        "act": "robo.policy.act:ACTPolicy",
        "diffusion": "robo.policy.diffusion:DiffusionPolicy",
        "flow": "robo.policy.flow:FlowPolicy",
    },
)


def make_policy(cfg: Any, features: Mapping[str, Any], stats: Mapping[str, Any] | None,
                *, load_pretrained: bool = True):
    """Build the policy named by cfg.name from the dataset's features and normalisation stats."""
    from robo.policy.config import policy_config

    pcfg = policy_config(cfg)
    return POLICIES.get(pcfg.name)(pcfg, features, stats, load_pretrained=load_pretrained)


def delta_timestamps(cfg: Any, fps: float, features: Mapping[str, Any]) -> dict[str, list[float]]:
    """The loader's delta_timestamps for a policy config (dataclass, mapping or OmegaConf node)."""
    from robo.policy.config import policy_config

    return policy_config(cfg).delta_timestamps(fps, list(features))
