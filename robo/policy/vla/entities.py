"""Entity tokens: observation.environment_state read as one prefix token per object.

The feature's `names` say the layout ("red.x", "red.y", ..., "left_pad.x"): the fields that share a
prefix before the first "." are one entity. Each entity gets its own projection of its fields plus
its name read by the frozen language encoder ("red", "left pad") through the instruction's own
projection, so an instruction's words and the entity they name meet in the same space and the
prefix transformer can pick the named object by attention instead of unpicking one state vector.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import nn

from robo.dataset.features import ENV_STATE
from robo.errors import RoboError


def entity_layout(feature: Mapping[str, Any] | None) -> list[tuple[str, list[int]]]:
    """[(entity, indices of its fields)] in first-appearance order, from the feature's names."""
    if feature is None:
        raise RoboError(f"policy.entity_tokens: the dataset has no {ENV_STATE} (record it, e.g. "
                        "env.environment_state=true, or set policy.entity_tokens=false)")
    names = feature.get("names")
    if isinstance(names, Mapping) and len(names) == 1:  # LeRobot also writes {"axes": [...]}
        names = next(iter(names.values()))
    size = 1
    for n in feature.get("shape", []):
        size *= int(n)
    if not isinstance(names, list) or len(names) != size:
        raise RoboError(f"policy.entity_tokens: {ENV_STATE} names {names!r} do not name its {size} fields "
                        "as entity.field (e.g. red.x)")
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        entity, dot, field = str(name).partition(".")
        if not dot or not entity or not field:
            raise RoboError(f"policy.entity_tokens: {ENV_STATE} field {name!r} is not named entity.field "
                            "(e.g. red.x)")
        groups.setdefault(entity, []).append(i)
    return list(groups.items())


class EntityTokens(nn.Module):
    """(B, D) normalised environment state -> (B, E, d) tokens, one per entity."""

    def __init__(self, layout: list[tuple[str, list[int]]], name_features: torch.Tensor, d: int):
        super().__init__()
        self.entities = [name for name, _ in layout]
        self.index = [torch.tensor(idx) for _, idx in layout]
        self.fields = nn.ModuleList(nn.Linear(len(idx), d) for _, idx in layout)
        # the encoder's features of each entity's name: recomputed from the frozen encoder, not saved
        self.register_buffer("names", name_features, persistent=False)
        self.kind = nn.Parameter(torch.randn(d) * 0.02)

    def forward(self, state: torch.Tensor, name_in: nn.Module) -> torch.Tensor:
        tokens = torch.stack([lin(state[:, idx]) for lin, idx in zip(self.fields, self.index, strict=True)], 1)
        return tokens + name_in(self.names)[None] + self.kind


def name_features(language, layout: list[tuple[str, list[int]]]) -> torch.Tensor:
    """(E, dim): the mean over its tokens of each entity's name, underscores read as spaces."""
    feats, mask = language([name.replace("_", " ") for name, _ in layout])
    m = mask.float()[..., None]
    return (feats * m).sum(1) / m.sum(1)
