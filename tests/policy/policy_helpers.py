"""Feature/stat tables shared by the policy tests."""

from __future__ import annotations

import numpy as np

from robo.dataset.features import is_image

NAMES = ["act", "bc", "diffusion", "flow", "vla"]


def table_stats(features: dict) -> dict:
    out = {}
    for key, ft in features.items():
        shape = (3, 1, 1) if is_image(key) else tuple(ft["shape"])
        out[key] = {"mean": np.zeros(shape), "std": np.ones(shape), "min": -np.ones(shape), "max": np.ones(shape)}
    return out
