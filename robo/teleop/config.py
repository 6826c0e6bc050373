"""Schema shared by the teleop sources (light)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from robo.config.schema import Schema, param


@dataclass
class TeleopConfig(Schema):
    name: str = param("the teleop source (its package under robo/teleop/)")

    def build(self, env: Any, seed: int) -> Any:
        """The source: `reset(obs, info, rng, index, episode)`, `act(obs) -> action`, `done`."""
        raise NotImplementedError(f"{type(self).__name__} does not say how to build its source")
