"""Feature/stat tables shared by the policy tests."""

from __future__ import annotations

import numpy as np
import torch

from robo.dataset.features import is_image

NAMES = ["act", "bc", "diffusion", "flow", "vla"]


def table_stats(features: dict) -> dict:
    out = {}
    for key, ft in features.items():
        shape = (3, 1, 1) if is_image(key) else tuple(ft["shape"])
        out[key] = {"mean": np.zeros(shape), "std": np.ones(shape), "min": -np.ones(shape), "max": np.ones(shape)}
    return out


# one 32 x 32 camera and a 2-d state: the camera-reading tests (test_vision, test_film)
SIZE = 32
CAMERA_FEATS = {"observation.state": {"dtype": "float32", "shape": [2]}, "action": {"dtype": "float32", "shape": [1]},
                "observation.images.top": {"dtype": "video", "shape": [SIZE, SIZE, 3]}}
CAMERA_STATS = {"observation.state": {"mean": [0.0, 0.0], "std": [1.0, 1.0], "min": [-1.0, -1.0], "max": [1.0, 1.0]},
                "action": {"mean": [0.0], "std": [0.5], "min": [-1.0], "max": [1.0]},
                "observation.images.top": {k: torch.full((3, 1, 1), v).numpy() for k, v in
                                           (("mean", 0.1), ("std", 0.3), ("min", 0.0), ("max", 1.0))}}
