"""Schemas of the `env`, `teleop` and `record` config nodes (light: no mujoco import).

Keep each dataclass in sync with its YAML under conf/ (the YAML comments explain the fields).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class ObstacleEnvConfig:
    name: str = "obstacle"
    task: str = "move the hand to the goal"
    fps: int = 30
    physics_substeps: int = 10
    episode_seconds: float = 4.0
    cameras: list[str] = field(default_factory=list)
    image_size: int = 96
    start_center: list[float] = field(default_factory=lambda: [0.0, 0.08])
    start_jitter: list[float] = field(default_factory=lambda: [0.02, 0.01])
    goal_center: list[float] = field(default_factory=lambda: [0.0, 0.25])
    goal_jitter: list[float] = field(default_factory=lambda: [0.03, 0.01])
    obstacle_center: list[float] = field(default_factory=lambda: [0.0, 0.17])
    obstacle_radius: float = 0.03
    goal_tolerance: float = 0.02
    terminate_on_collision: bool = True
    expert_clearance: float = 0.075
    expert_approach: float = 0.06
    expert_seconds: list[float] = field(default_factory=lambda: [1.5, 2.0])


@dataclass
class PickPlaceEnvConfig:
    name: str = "pick_place"
    task: str = "put the cube in the bin"
    fps: int = 30
    physics_substeps: int = 10
    episode_seconds: float = 7.0
    cameras: list[str] = field(default_factory=lambda: ["top", "wrist"])
    image_size: int = 96
    cube_x: list[float] = field(default_factory=lambda: [0.14, 0.21])
    cube_y: list[float] = field(default_factory=lambda: [-0.04, 0.09])
    cube_yaw: list[float] = field(default_factory=lambda: [-0.785, 0.785])
    cube_size: float = 0.03
    bin_center: list[float] = field(default_factory=lambda: [0.1, -0.16])
    bin_jitter: list[float] = field(default_factory=lambda: [0.01, 0.01])
    expert_speed: float = 1.0


ENV_SCHEMAS = {"obstacle": ObstacleEnvConfig, "pick_place": PickPlaceEnvConfig}


@dataclass
class ScriptedTeleopConfig:
    name: str = "scripted"


@dataclass
class ReplayTeleopConfig:
    name: str = "replay"
    dataset: str = "data/raw"
    episodes: Optional[list[int]] = None


TELEOP_SCHEMAS = {"scripted": ScriptedTeleopConfig, "replay": ReplayTeleopConfig}


@dataclass
class RecordConfig:
    episodes: int = 20
    seed: int = 0
    resume: bool = False
    overwrite: bool = False
    discard_failed: bool = True
    max_attempts: int = 5
    realtime: bool = False
    video_codec: str = "h264"
