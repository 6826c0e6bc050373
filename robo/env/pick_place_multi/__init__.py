"""pick_place_multi: the pick_place arm puts the named one of several coloured cubes on the named
one of several pads ("put the green cube on the left pad"). The task and its scripted expert are
in `task.py`."""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import Invalid, param
from robo.env.config import TaskConfig

# The colours `objects` may name (RGBA); the pads are grey, unlike any of them.
COLOURS: dict[str, tuple[float, float, float, float]] = {
    "red": (0.9, 0.2, 0.15, 1.0),
    "green": (0.2, 0.7, 0.25, 1.0),
    "blue": (0.15, 0.35, 0.9, 1.0),
    "yellow": (0.95, 0.85, 0.15, 1.0),
    "orange": (0.95, 0.5, 0.1, 1.0),
    "purple": (0.55, 0.25, 0.75, 1.0),
    "cyan": (0.1, 0.8, 0.85, 1.0),
}


def _names(key: str, names: list[str], what: str) -> None:
    if len(names) < 2:
        raise Invalid(key, f"name at least two {what} (the instruction picks one)")
    if len(set(names)) != len(names):
        raise Invalid(key, "names must differ")


@dataclass
class PickPlaceMultiConfig(TaskConfig):
    objects: list[str] = param(f"cube colours, one cube each ({', '.join(COLOURS)})")
    targets: list[str] = param("pad names (e.g. left, right)")
    target_centers: list[list[float]] = param("pad centres [x, y] (m), one per target, in the order of `targets`")
    target_jitter: list[float] = param("pads drawn uniformly within +- this around their centres (m)")
    target_size: float = param("pad edge (m); success: the cube's centre over the pad", min=0.005)
    cube_x: list[float] = param("cube start x range (m, base at the origin, the arm faces +x)")
    cube_y: list[float] = param("cube start y range (m)")
    cube_yaw: list[float] = param("cube start yaw range (rad)")
    cube_size: float = param("cube edge (m)", min=0.005)
    cube_spacing: float = param("least distance between cube centres at the start (m): the open "
                                "gripper fits between them", min=0.0)
    expert_speed: float = param("expert: speed factor of its motions (2 = twice as fast)", min=0.01)
    environment_state: bool = param("also observe observation.environment_state (LeRobot's key): each cube's "
                                    "x, y, z, sin and cos of 4 x yaw, then each pad's x, y; false: the cameras "
                                    "alone say where things are")
    expert_roll_noise: float = param("expert: std of a random offset to its grasp roll (rad), drawn per demo "
                                     "(as pick_place's)", min=0.0)
    expert_approach_noise: float = param("expert: std (m, per axis) of where its first waypoint over the cube "
                                         "misses it, drawn per demo; it then moves over the cube (0.4 s) before "
                                         "coming down, so demos show the correction a policy's imprecise first "
                                         "chunk needs", min=0.0)

    def check(self) -> None:
        for key in ("target_jitter", "cube_x", "cube_y", "cube_yaw"):
            if len(getattr(self, key)) != 2:
                raise Invalid(key, "must have two numbers")
        _names("objects", self.objects, "cubes")
        unknown = [o for o in self.objects if o not in COLOURS]
        if unknown:
            raise Invalid("objects", f"unknown colour '{unknown[0]}' (known: {', '.join(COLOURS)})")
        _names("targets", self.targets, "pads")
        centres = self.target_centers
        if len(centres) != len(self.targets) or any(len(c) != 2 for c in centres):
            raise Invalid("target_centers", f"give one [x, y] per target ({len(self.targets)})")
        if self.cube_spacing < self.cube_size * 2**0.5:
            raise Invalid("cube_spacing", f"must be >= the cube's diagonal ({self.cube_size * 2**0.5:.4f}): "
                                          "cubes would overlap")
        # Pads apart from each other and from the cubes' start region (their largest extent).
        reach = self.target_size / 2 + max(abs(v) for v in self.target_jitter)
        clear = reach + self.cube_size / 2**0.5
        for i, (x, y) in enumerate(centres):
            gap_x = max(self.cube_x[0] - x, x - self.cube_x[1])
            gap_y = max(self.cube_y[0] - y, y - self.cube_y[1])
            if max(gap_x, gap_y) < clear:
                raise Invalid("target_centers", f"pad '{self.targets[i]}' overlaps the cubes' start region")
            for j in range(i):
                if max(abs(x - centres[j][0]), abs(y - centres[j][1])) < 2 * reach:
                    raise Invalid("target_centers", f"pads '{self.targets[j]}' and '{self.targets[i]}' overlap")

    def build(self, fast_visual: bool = True):
        from robo.env.pick_place_multi.task import PickPlaceMultiEnv

        return PickPlaceMultiEnv(self, fast_visual=fast_visual)


CONFIG = PickPlaceMultiConfig
