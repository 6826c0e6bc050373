"""Servo encoders and calibration maths (Feetech STS3215-like: 12-bit, 4096 ticks per turn).

A calibration maps raw ticks to joint values per motor:
    homed = raw - homing_offset                      (homing puts the range middle at 2047)
    value = mid + sign * (homed - 2047) / ticks_per_unit,   sign = +1 (drive_mode 0) or -1 (1)
where `mid` (the middle of the joint's nominal range) and `ticks_per_unit` (4096 / 2π for a
revolute joint, through a pinion for a sliding finger) come from the robot's description.
`range_min`/`range_max` are homed ticks at the joint's mechanical limits; goals are clipped
to them.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

TICKS = 4096
HALF_TURN = 2047


@dataclass(frozen=True)
class MotorSpec:
    """What the robot's description says about one motor."""

    name: str
    id: int
    lower: float  # nominal joint range, joint units
    upper: float
    ticks_per_unit: float

    @property
    def mid(self) -> float:
        return 0.5 * (self.lower + self.upper)


@dataclass(frozen=True)
class UnitParams:
    """How one physical unit happens to be assembled (unknown to the host before calibration)."""

    direction: int  # +1 or -1: which way the encoder counts when the joint moves positively
    mid_tick: float  # raw reading with the joint at the middle of its range


def unit_parameters(robot_id: str, specs: list[MotorSpec]) -> dict[str, UnitParams]:
    """Per-unit assembly, a deterministic function of the robot id (like serial numbers)."""
    digest = hashlib.sha256(robot_id.encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    units = {}
    for spec in specs:
        half_span = 0.5 * (spec.upper - spec.lower) * spec.ticks_per_unit
        margin = math.ceil(half_span) + 16
        if margin >= TICKS - margin:
            raise ValueError(f"motor {spec.name}: range does not fit in one encoder turn")
        units[spec.name] = UnitParams(
            direction=int(rng.choice([-1, 1])), mid_tick=float(rng.integers(margin, TICKS - margin))
        )
    return units


@dataclass
class MotorCalibration:
    id: int
    drive_mode: int = 0
    homing_offset: int = 0
    range_min: int = 0
    range_max: int = TICKS - 1

    def to_json(self) -> dict:
        return {"id": int(self.id), "drive_mode": int(self.drive_mode),
                "homing_offset": int(self.homing_offset), "range_min": int(self.range_min),
                "range_max": int(self.range_max)}


def identity_calibration(specs: list[MotorSpec]) -> dict[str, MotorCalibration]:
    """What an uncalibrated host assumes: no offset, no inversion, the whole turn."""
    return {s.name: MotorCalibration(id=s.id) for s in specs}


def ticks_to_values(raw: np.ndarray, specs: list[MotorSpec], cal: dict[str, MotorCalibration]) -> np.ndarray:
    out = np.empty(len(specs))
    for i, s in enumerate(specs):
        c = cal[s.name]
        sign = -1.0 if c.drive_mode else 1.0
        out[i] = s.mid + sign * (float(raw[i]) - c.homing_offset - HALF_TURN) / s.ticks_per_unit
    return out


def values_to_ticks(values: np.ndarray, specs: list[MotorSpec], cal: dict[str, MotorCalibration]) -> np.ndarray:
    """Goal ticks for joint values, clipped to the calibrated range and to the encoder."""
    out = np.empty(len(specs), dtype=np.int64)
    for i, s in enumerate(specs):
        c = cal[s.name]
        sign = -1.0 if c.drive_mode else 1.0
        homed = HALF_TURN + sign * (float(values[i]) - s.mid) * s.ticks_per_unit
        homed = min(max(homed, c.range_min), c.range_max)
        out[i] = min(max(int(round(homed + c.homing_offset)), 0), TICKS - 1)
    return out


class SimMotorBus:
    """The servo bus of a simulated arm: raw encoder ticks of the sim's joints, goal ticks in.

    `stuck` names motors whose encoder reading is frozen (a fault to rehearse calibration on).
    """

    def __init__(self, specs: list[MotorSpec], units: dict[str, UnitParams], stuck: list[str] | None = None):
        self.specs = specs
        self.units = units
        self.stuck = set(stuck or [])
        unknown = self.stuck - {s.name for s in specs}
        if unknown:
            raise ValueError(f"stuck motors {sorted(unknown)} are not on this bus")
        self._frozen: dict[str, int] = {}
        self.torque_enabled = False

    def raw_from_joints(self, q: np.ndarray) -> np.ndarray:
        """What the encoders read with the joints at q (quantised to whole ticks)."""
        out = np.empty(len(self.specs), dtype=np.int64)
        for i, s in enumerate(self.specs):
            u = self.units[s.name]
            tick = int(round(u.mid_tick + u.direction * (float(q[i]) - s.mid) * s.ticks_per_unit))
            tick = min(max(tick, 0), TICKS - 1)
            if s.name in self.stuck:
                tick = self._frozen.setdefault(s.name, tick)
            out[i] = tick
        return out

    def joints_from_goal(self, goal: np.ndarray) -> np.ndarray:
        """The joint positions each servo drives to for goal ticks (its own position loop)."""
        out = np.empty(len(self.specs))
        for i, s in enumerate(self.specs):
            u = self.units[s.name]
            out[i] = s.mid + u.direction * (float(goal[i]) - u.mid_tick) / s.ticks_per_unit
        return out
