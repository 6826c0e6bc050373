"""Schema of the `eval` config node (light: no torch or mujoco import)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class EvalConfig:
    episodes: int = 50
    seed: int = 100000  # episode i runs on seed + i; must not overlap the recording seeds
    workers: int = 2  # parallel worker processes, each with its own simulator and policy copy
    videos: int = 3  # first N episodes saved as MP4 rollouts
    n_action_steps: Optional[int] = None  # actions executed per predicted chunk; null: the policy's
    temporal_ensemble: Optional[float] = None  # ACT: weight exp(-k*i) over overlapping chunks; null: off
    overlay_demos: int = 40  # expert demonstrations drawn in the obstacle overlay PNG
    device: str = "cpu"


@dataclass
class ReportConfig:
    policies: list[str] = field(default_factory=lambda: ["bc", "act", "diffusion", "flow"])
