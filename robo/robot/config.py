"""Schemas of the `robot` and `calibrate` config nodes (light: no mujoco import)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class SimRobotConfig:
    name: str = "sim"
    id: str = "sim_arm_0"
    stuck_motors: list[str] = field(default_factory=list)


ROBOT_SCHEMAS = {"sim": SimRobotConfig}


@dataclass
class CalibrateConfig:
    overwrite: bool = True
    min_range_ticks: int = 200
    sweep_seconds: float = 1.5
