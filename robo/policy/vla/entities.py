"""Entity tokens: observation.environment_state read as one prefix token per object.

The feature's `names` say the layout ("red.x", "red.y", ..., "left_pad.x"): the fields that share a
prefix before the first "." are one entity. Each entity gets its own projection of its fields plus
its name read by the frozen language encoder ("red", "left pad") through the instruction's own
projection, so an instruction's words and the entity they name meet in the same space and the
prefix transformer can pick the named object by attention instead of unpicking one state vector.
With `grounding`, each token also carries how well its name matches the instruction's words (the
frozen encoder's best cosine per word of the name), so the named object stands out by a number the
prefix has not had to learn; attention that only learns it blends the objects' positions.
With `contrast`, it also gets its share among the entities of its kind: names that differ only in some
words ("left pad", "right pad") are one kind, and only those words ("left", "right") are scored, in a
softmax over the kind. A shared word ("pad") then no longer halves the margin, and a phrasing that
says "target" instead of "pad" no longer moves the score.
"""

from __future__ import annotations

import math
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
        raise RoboError(f"policy.entity_tokens: the policy does not read {ENV_STATE} (set "
                        "policy.environment_state=true, recorded with env.environment_state=true; or set "
                        "policy.entity_tokens=false)")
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
                 name_words: tuple[torch.Tensor, torch.Tensor] | None = None,
                 kinds: tuple[torch.Tensor, torch.Tensor] | None = None):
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
        self.contrast = kinds is not None
        if self.contrast:  # (E, W) distinctive words of each name and the (E, E) same-kind matrix
            self.register_buffer("distinct", kinds[0], persistent=False)
            self.register_buffer("same_kind", kinds[1], persistent=False)
            self.log_temperature = nn.Parameter(torch.tensor(math.log(0.05)))
            self.grounding = nn.Linear(2, d)

    def forward(self, state: torch.Tensor, name_in: nn.Module, instruction: torch.Tensor | None = None,
                mask: torch.Tensor | None = None) -> torch.Tensor:
        """`instruction`, `mask`: the encoder's (B, L, dim) token features and (B, L) mask (grounding)."""
        tokens = torch.stack([lin(state[:, idx]) for lin, idx in zip(self.fields, self.index, strict=True)], 1)
        tokens = tokens + name_in(self.names)[None] + self.kind
        if self.grounding is not None:
            score = self.match(instruction, mask)[..., None]
            if self.contrast:
                score = torch.cat([score, self.share(instruction, mask)[..., None]], -1)
            tokens = tokens + self.grounding(score)
        return tokens

    def match(self, instruction: torch.Tensor, mask: torch.Tensor, which: torch.Tensor | None = None) -> torch.Tensor:
        """(B, E): per entity, the mean over its name's words (or the `which` of them) of the best cosine
        with a word of the instruction ([CLS] and [SEP] left out); 0 for an instruction without words ("")."""
        words = content_mask(mask)
        sim = torch.einsum("ewd,bld->bewl", self.words, F.normalize(instruction, dim=-1))
        best = sim.masked_fill(~words[:, None, None, :], -2.0).amax(-1)  # (B, E, W)
        m = (self.words_mask if which is None else which).float()[None]
        score = (best * m).sum(-1) / m.sum(-1)
        return torch.where(words.any(1)[:, None], score, torch.zeros_like(score))

    def share(self, instruction: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """(B, E): each entity's softmax share, over the entities of its kind, of its distinctive words'
        match (uniform for an instruction without words)."""
        logits = self.match(instruction, mask, self.distinct) / self.log_temperature.exp()
        kin = logits[:, None, :].masked_fill(~self.same_kind[None], -math.inf)  # (B, E, E')
        return (logits - torch.logsumexp(kin, -1)).exp()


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


def name_kinds(language, layout: list[tuple[str, list[int]]]) -> tuple[torch.Tensor, torch.Tensor]:
    """(E, W) mask of each name's distinctive words (those no other name has; all of them if it has
    none), aligned with `name_words`' positions, and the (E, E) matrix of entities of one kind (the
    same words left once those are taken out)."""
    ids = [language.token_ids(name.replace("_", " "))[1:-1] for name, _ in layout]  # [CLS] ... [SEP]
    width = max(len(i) for i in ids) + 2
    distinct = torch.zeros(len(ids), width, dtype=torch.bool)
    rest = []
    for e, mine in enumerate(ids):
        others = {t for o, theirs in enumerate(ids) if o != e for t in theirs}
        own = [t not in others for t in mine]
        if not any(own):
            own = [True] * len(mine)
        distinct[e, 1:1 + len(mine)] = torch.tensor(own)
        rest.append(frozenset(t for t, o in zip(mine, own, strict=True) if not o))
    same = torch.tensor([[a == b for b in rest] for a in rest])
    return distinct, same
