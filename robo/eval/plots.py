"""Pictures of an evaluation: the obstacle scene from above with demos and rollouts."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def overlay_png(path: Path, env_cfg: Any, demos: Sequence[np.ndarray], rollouts: Sequence[dict[str, Any]],
                title: str) -> None:
    """Top view: obstacle, goal region, expert hand paths (grey) and policy rollouts (coloured)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    fig, ax = plt.subplots(figsize=(5, 5), dpi=120)
    cx, cy = env_cfg.obstacle_center
    ax.add_patch(Circle((cx, cy), env_cfg.obstacle_radius, color="#d9382a", alpha=0.85, label="obstacle"))
    gx, gy = env_cfg.goal_center
    ax.add_patch(Circle((gx, gy), env_cfg.goal_tolerance, color="#2f9e44", alpha=0.5, label="goal"))
    for i, demo in enumerate(demos):
        # Wide and pale underneath, so the demonstrations show where rollouts retrace them.
        ax.plot(demo[:, 0], demo[:, 1], color="0.45", lw=3.0, alpha=0.3, solid_capstyle="round",
                label="expert" if i == 0 else None)
    for flag, colour, label in ((True, "#1c7ed6", "policy: success"), (False, "#e8590c", "policy: failure")):
        first = True
        for r in rollouts:
            if bool(r["success"]) != flag or not r["hand_path"]:
                continue
            p = np.asarray(r["hand_path"])
            ax.plot(p[:, 0], p[:, 1], color=colour, lw=1.0, alpha=0.9, label=label if first else None)
            first = False
    ax.plot(0, 0, "ks", ms=6, label="arm base")
    ax.set_aspect("equal")
    ax.set_xlim(-0.22, 0.22)
    ax.set_ylim(-0.04, 0.32)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def success_bars(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Bar chart of success rate per policy with the 95% Wilson interval as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["policy"] for r in rows]
    rate = np.array([r["success_rate"] for r in rows])
    low = np.clip(rate - np.array([r["success_ci_low"] for r in rows]), 0, None)
    high = np.clip(np.array([r["success_ci_high"] for r in rows]) - rate, 0, None)
    coll = [r.get("collision_rate") for r in rows]
    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=120)
    x = np.arange(len(rows))
    ax.bar(x - 0.18, rate, 0.36, yerr=[low, high], capsize=4, color="#1c7ed6", label="success")
    if any(c is not None for c in coll):
        ax.bar(x + 0.18, [c or 0.0 for c in coll], 0.36, color="#d9382a", label="collision")
    ax.set_xticks(x, names)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("rate over eval episodes")
    ax.legend(fontsize=8)
    ax.set_title("policy comparison (95% Wilson interval)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
