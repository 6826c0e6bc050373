"""Schema of the `deploy` config node (light)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class DeployConfig:
    host: str = "127.0.0.1"
    port: int = 8765
