"""Entity tokens: observation.environment_state read as one prefix token per object.

The feature's `names` say the layout ("red.x", "red.y", ..., "left_pad.x"): the fields that share a
prefix before the first "." are one entity. Each entity gets its own projection of its fields plus
its name read by the frozen language encoder ("red", "left pad") through the instruction's own
projection, so an instruction's words and the entity they name meet in the same space and the
prefix transformer can pick the named object by attention instead of unpicking one state vector.
With `grounding`, each token also carries how well its name matches the instruction's words (the
frozen encoder's best cosine per word of the name), so the named object stands out by a number the
prefix has not had to learn; attention that only learns it blends the objects' positions.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
import torch.nn.functional as F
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

    def __init__(self, layout: list[tuple[str, list[int]]], name_features: torch.Tensor, d: int,
                 name_words: tuple[torch.Tensor, torch.Tensor] | None = None):
        super().__init__()
        self.entities = [name for name, _ in layout]
        self.index = [torch.tensor(idx) for _, idx in layout]
        self.fields = nn.ModuleList(nn.Linear(len(idx), d) for _, idx in layout)
        # the encoder's features of each entity's name: recomputed from the frozen encoder, not saved
        self.register_buffer("names", name_features, persistent=False)
        self.kind = nn.Parameter(torch.randn(d) * 0.02)
        self.grounding = None
        if name_words is not None:  # (E, W, dim) unit vectors of each name's words and their (E, W) mask
            self.register_buffer("words", name_words[0], persistent=False)
            self.register_buffer("words_mask", name_words[1], persistent=False)
            self.grounding = nn.Linear(1, d)

    def forward(self, state: torch.Tensor, name_in: nn.Module, instruction: torch.Tensor | None = None,
                mask: torch.Tensor | None = None) -> torch.Tensor:
        """`instruction`, `mask`: the encoder's (B, L, dim) token features and (B, L) mask (grounding)."""
        tokens = torch.stack([lin(state[:, idx]) for lin, idx in zip(self.fields, self.index, strict=True)], 1)
        tokens = tokens + name_in(self.names)[None] + self.kind
        if self.grounding is not None:
            tokens = tokens + self.grounding(self.match(instruction, mask)[..., None])
        return tokens

    def match(self, instruction: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """(B, E): per entity, the mean over its name's words of the best cosine with a word of the
        instruction ([CLS] and [SEP] left out); 0 for an instruction without words ("")."""
        words = content_mask(mask)
        sim = torch.einsum("ewd,bld->bewl", self.words, F.normalize(instruction, dim=-1))
        best = sim.masked_fill(~words[:, None, None, :], -2.0).amax(-1)  # (B, E, W)
        m = self.words_mask.float()[None]
        score = (best * m).sum(-1) / m.sum(-1)
        return torch.where(words.any(1)[:, None], score, torch.zeros_like(score))


def content_mask(mask: torch.Tensor) -> torch.Tensor:
    """(B, L) mask of a tokenised batch without each row's first ([CLS]) and last ([SEP]) token."""
    n = mask.sum(1, keepdim=True)
    pos = torch.arange(mask.shape[1], device=mask.device)[None]
    return mask & (pos > 0) & (pos < n - 1)


def name_words(language, layout: list[tuple[str, list[int]]]) -> tuple[torch.Tensor, torch.Tensor]:
    """(E, W, dim) unit feature vectors of each entity name's words and their (E, W) mask."""
    feats, mask = language([name.replace("_", " ") for name, _ in layout])
    words = content_mask(mask)
    if not bool(words.any(1).all()):
        raise RoboError("policy.entity_grounding: an entity name without words")
    return F.normalize(feats, dim=-1) * words[..., None], words


def name_features(language, layout: list[tuple[str, list[int]]]) -> torch.Tensor:
    """(E, dim): the mean over its tokens of each entity's name, underscores read as spaces."""
    feats, mask = language([name.replace("_", " ") for name, _ in layout])
    m = mask.float()[..., None]
    return (feats * m).sum(1) / m.sum(1)
