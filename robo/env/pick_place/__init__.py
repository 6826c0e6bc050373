"""pick_place: an SO-100-like arm (5 joints + gripper) picks a cube and puts it in a bin. The
task and its scripted expert are in `task.py`."""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import Invalid, param
from robo.env.config import TaskConfig


@dataclass
class PickPlaceConfig(TaskConfig):
    cube_x: list[float] = param("cube start x range (m, base at the origin, the arm faces +x)")
    cube_y: list[float] = param("cube start y range (m)")
    cube_yaw: list[float] = param("cube start yaw range (rad)")
    cube_size: float = param("cube edge (m)", min=0.005)
    bin_center: list[float] = param("bin centre (m)")
    bin_jitter: list[float] = param("bin drawn uniformly within +- this around the centre (m)")
    expert_speed: float = param("expert: speed factor of its motions (2 = twice as fast)", min=0.01)
    expert_roll_noise: float = param("expert: std of a random offset to its grasp roll (rad), drawn per demo: "
                                     "demonstrations then grasp off the cube's axis and carry it so", min=0.0)
    expert_approach_noise: float = param("expert: std (m, per axis) of where its first waypoint over the cube "
                                         "misses it, drawn per demo; it then moves over the cube (0.4 s) before "
                                         "coming down, so demos show the correction a policy's imprecise first "
                                         "chunk needs", min=0.0)

    def check(self) -> None:
        for key in ("cube_x", "cube_y", "cube_yaw", "bin_center", "bin_jitter"):
            if len(getattr(self, key)) != 2:
                raise Invalid(key, "must have two numbers")

    def build(self, fast_visual: bool = True):
        from robo.env.pick_place.task import PickPlaceEnv

        return PickPlaceEnv(self, fast_visual=fast_visual)


CONFIG = PickPlaceConfig
