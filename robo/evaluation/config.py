"""Schema of the `eval` config node (light)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EvalConfig:
    episodes: int = 50
    seed: int = 100000
    workers: int = 2
