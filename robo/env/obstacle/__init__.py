"""obstacle: a planar two-link arm brings its hand past a post to a goal (left or right: the
multimodal task). The task and its scripted expert are in `task.py`."""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import Invalid, param
from robo.env.config import TaskConfig


@dataclass
class ObstacleConfig(TaskConfig):
    start_center: list[float] = param("hand start region centre (m, top view; base at the origin)")
    start_jitter: list[float] = param("start drawn uniformly within +- this around the centre (m)")
    goal_center: list[float] = param("goal region centre (m)")
    goal_jitter: list[float] = param("goal drawn within +- this (m); the goal is not observed")
    obstacle_center: list[float] = param("the post in the middle (m)")
    obstacle_radius: float = param("post radius (m)", min=0.0)
    goal_tolerance: float = param("success: hand within this distance of the goal (m)", min=0.0)
    terminate_on_collision: bool = param("touching the post ends the episode as a failure")
    expert_clearance: float = param("expert: distance of its via point from the post centre (m)", min=0.0)
    expert_approach: float = param("expert: both sides head straight for the post until this far from it (m)",
                                   min=0.0)
    expert_seconds: list[float] = param("expert: duration of its motion, drawn per episode in [lo, hi] (s)")

    def check(self) -> None:
        for key in ("start_center", "start_jitter", "goal_center", "goal_jitter", "obstacle_center",
                    "expert_seconds"):
            if len(getattr(self, key)) != 2:
                raise Invalid(key, "must have two numbers")

    def build(self, fast_visual: bool = True):
        from robo.env.obstacle.task import ObstacleEnv

        return ObstacleEnv(self, fast_visual=fast_visual)


CONFIG = ObstacleConfig
