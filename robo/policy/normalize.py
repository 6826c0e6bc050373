"""Per-feature normalisation from the dataset's stats (LeRobot stats.json layout).

Modes: `mean_std` -> (x - mean) / std; `min_max` -> [-1, 1] from min/max; `identity`.
A dimension that is constant in the data (std or max - min ~ 0) normalises to 0 whatever its
value, and unnormalises to its constant.
The mode of a feature is looked up by its exact key first, then by its type (STATE, VISUAL,
ACTION). Stats are buffers that are *not* in the state dict: a checkpoint stores them in their own
file, so a checkpoint without statistics fails loudly instead of running unnormalised.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from torch import nn

from robo.dataset.features import is_image
from robo.errors import RoboError

MODES = ("mean_std", "min_max", "identity")
NEEDS = {"mean_std": ("mean", "std"), "min_max": ("min", "max"), "identity": ()}
CONSTANT = 1e-6  # relative spread under which a dimension counts as constant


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
            names = (f"n{i}_a", f"n{i}_b", f"n{i}_keep")
            a, b = (torch.as_tensor(np.asarray(have[s], dtype=np.float32)).reshape(shape)
                    for s in NEEDS[mode])
            if mode == "mean_std":
                offset, scale = a, b
            else:  # min_max to [-1, 1]
                offset, scale = (a + b) / 2, (b - a) / 2
            # A dimension constant in the data has no scale to learn from: it maps to 0 (and back
            # to its constant), instead of dividing whatever it is at eval time by ~0.
            keep = (scale > CONSTANT * offset.abs().clamp_min(1.0)).float()
            self.register_buffer(names[0], offset, persistent=False)
            self.register_buffer(names[1], torch.where(keep > 0, scale, torch.ones_like(scale)), persistent=False)
            self.register_buffer(names[2], keep, persistent=False)
            self._buffers_of[key] = names

    def normalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        names = self._buffers_of.get(key)
        if names is None:
            return x
        offset, scale, keep = (getattr(self, n) for n in names)
        return (x - offset) / scale * keep

    def unnormalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        names = self._buffers_of.get(key)
        if names is None:
            return x
        offset, scale, keep = (getattr(self, n) for n in names)
        return x * scale * keep + offset

    def scales(self, keys) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """(offset, scale) of each key: normalised = (x - offset) / scale (identity: 0 and 1)."""
        out = {}
        for key in keys:
            names = self._buffers_of.get(key)
            if names is None:
                out[key] = (np.zeros(1, np.float32), np.ones(1, np.float32))
            else:
                out[key] = tuple(getattr(self, n).detach().cpu().numpy().reshape(-1) for n in names[:2])
        return out

    def constant_dims(self, key: str) -> torch.Tensor | None:
        """Boolean mask of the dimensions of `key` that are constant in the data (None: identity)."""
        names = self._buffers_of.get(key)
        return None if names is None else getattr(self, names[2]) == 0
