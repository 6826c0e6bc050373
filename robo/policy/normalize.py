"""Per-feature normalisation from the dataset's stats (LeRobot stats.json layout).

Modes: `mean_std` -> (x - mean) / std; `min_max` -> [-1, 1] from min/max; `identity`.
The mode of a feature is looked up by its exact key first, then by its type (STATE, VISUAL,
ACTION). Stats are buffers that are *not* in the state dict: a checkpoint stores them in their own
file, so a checkpoint without statistics fails loudly instead of running unnormalised.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import torch
from torch import nn

from robo.dataset.features import is_image
from robo.errors import RoboError

MODES = ("mean_std", "min_max", "identity")
NEEDS = {"mean_std": ("mean", "std"), "min_max": ("min", "max"), "identity": ()}
EPS = 1e-8


def feature_type(key: str, feature: Mapping[str, Any]) -> str:
    if key == "action":
        return "ACTION"
    if feature.get("dtype") in ("video", "image") or is_image(key):
        return "VISUAL"
    return "STATE"


def _stat_shape(key: str, feature: Mapping[str, Any]) -> tuple[int, ...]:
    if feature_type(key, feature) == "VISUAL":
        return (3, 1, 1)  # per channel, broadcast over (C, H, W)
    return tuple(int(s) for s in feature["shape"])


class Normalizer(nn.Module):
    def __init__(self, features: Mapping[str, Mapping[str, Any]], stats: Mapping[str, Any] | None,
                 modes: Mapping[str, str]):
        super().__init__()
        self.modes: dict[str, str] = {}
        self._buffers_of: dict[str, tuple[str, str]] = {}
        stats = stats or {}
        for i, (key, feature) in enumerate(features.items()):
            mode = modes.get(key, modes.get(feature_type(key, feature), "identity"))
            if mode not in MODES:
                raise RoboError(f"policy.normalization: unknown mode '{mode}' for {key} (use {MODES})")
            self.modes[key] = mode
            if mode == "identity":
                continue
            have = stats.get(key)
            missing = [s for s in NEEDS[mode] if have is None or s not in have]
            if missing:
                raise RoboError(
                    f"normalisation stats lack {key}/{missing} (mode {mode}): run `robo stats` on the "
                    "dataset or set policy.normalization"
                )
            shape = _stat_shape(key, feature)
            names = (f"n{i}_a", f"n{i}_b")
            a, b = (torch.as_tensor(np.asarray(have[s], dtype=np.float32)).reshape(shape)
                    for s in NEEDS[mode])
            if mode == "mean_std":
                scale = b.clamp_min(1e-6)  # std: constant dims stay finite
                offset = a
            else:  # min_max to [-1, 1]
                scale = ((b - a) / 2).clamp_min(EPS)
                offset = (a + b) / 2
            self.register_buffer(names[0], offset, persistent=False)
            self.register_buffer(names[1], scale, persistent=False)
            self._buffers_of[key] = names

    def normalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        names = self._buffers_of.get(key)
        if names is None:
            return x
        return (x - getattr(self, names[0])) / getattr(self, names[1])

    def unnormalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        names = self._buffers_of.get(key)
        if names is None:
            return x
        return x * getattr(self, names[1]) + getattr(self, names[0])
