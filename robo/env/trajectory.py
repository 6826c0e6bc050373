"""Time scalings and paths the scripted experts follow."""

from __future__ import annotations

import numpy as np


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Smooth 0→1 time scaling with zero velocity and acceleration at both ends."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def catmull_rom(points: np.ndarray, per_segment: int = 64) -> np.ndarray:
    """Dense C1 curve through `points` (uniform Catmull-Rom, ends extended straight)."""
    p = np.concatenate([2 * points[:1] - points[1:2], points, 2 * points[-1:] - points[-2:-1]])
    u = np.linspace(0.0, 1.0, per_segment, endpoint=False)[:, None]
    out = []
    for i in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        m1, m2 = (p2 - p0) / 2, (p3 - p1) / 2
        out.append((2 * u**3 - 3 * u**2 + 1) * p1 + (u**3 - 2 * u**2 + u) * m1
                   + (-2 * u**3 + 3 * u**2) * p2 + (u**3 - u**2) * m2)
    return np.concatenate([*out, points[-1:]])


def along_path(path: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at fractions `s` of the arc length of the polyline `path`."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    target = np.clip(s, 0.0, 1.0) * arc[-1]
    return np.stack([np.interp(target, arc, path[:, k]) for k in range(path.shape[1])], axis=1)
