"""Calibration files: one JSON per robot id under paths.calibration, and plausibility checks.

    {"robot_id": "sim_arm_0",
     "motors": {"shoulder": {"id": 1, "drive_mode": 0, "homing_offset": -312,
                             "range_min": 874, "range_max": 3221}, ...}}
"""

from __future__ import annotations

import json
from pathlib import Path

from robo.errors import RoboError
from robo.robot.motors import TICKS, MotorCalibration, MotorSpec

KEYS = ("id", "drive_mode", "homing_offset", "range_min", "range_max")
MIN_PLAUSIBLE_TICKS = 20  # a joint whose range is a few ticks did not move while calibrating


def calibration_path(directory: str | Path, robot_id: str) -> Path:
    return Path(directory) / f"{robot_id}.json"


def save(path: Path, robot_id: str, cal: dict[str, MotorCalibration]) -> Path:
    """Write durably (robo.atomic): a crash never leaves half a file."""
    from robo import atomic

    path = Path(path)
    atomic.write_json(path, {"robot_id": robot_id, "motors": {name: c.to_json() for name, c in cal.items()}})
    return path


def load(path: Path, robot_id: str, specs: list[MotorSpec],
         hint: str = "run `robo calibrate` with the same env and robot") -> dict[str, MotorCalibration]:
    """Read and check a calibration file against the robot's motors."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise RoboError(f"{path}: unreadable calibration file ({e}); {hint}") from None
    if doc.get("robot_id") != robot_id:
        raise RoboError(f"{path}: robot_id is {doc.get('robot_id')!r}, expected {robot_id!r}; {hint}")
    motors = doc.get("motors")
    names = [s.name for s in specs]
    if not isinstance(motors, dict) or sorted(motors) != sorted(names):
        have = sorted(motors) if isinstance(motors, dict) else motors
        raise RoboError(f"{path}: calibrates motors {have}, this robot has {names}; {hint}")
    cal = {}
    for spec in specs:
        entry = motors[spec.name]
        if not isinstance(entry, dict) or any(not isinstance(entry.get(k), int) for k in KEYS):
            raise RoboError(f"{path}: motors.{spec.name} needs integer {', '.join(KEYS)}; {hint}")
        c = MotorCalibration(**{k: entry[k] for k in KEYS})
        if c.id != spec.id:
            raise RoboError(f"{path}: motors.{spec.name}.id is {c.id}, the bus has id {spec.id}; {hint}")
        check(spec, c, str(path))
        cal[spec.name] = c
    return cal


def check(spec: MotorSpec, c: MotorCalibration, where: str,
          min_range_ticks: int = MIN_PLAUSIBLE_TICKS) -> None:
    """Reject implausible values: a bad drive mode, an empty or tiny range, one beyond a turn."""
    if c.drive_mode not in (0, 1):
        raise RoboError(f"{where}: motor {spec.name!r} drive_mode {c.drive_mode} (must be 0 or 1)")
    span = c.range_max - c.range_min
    min_range_ticks = max(min_range_ticks, MIN_PLAUSIBLE_TICKS)
    if span < min_range_ticks:
        raise RoboError(
            f"{where}: motor {spec.name!r} (id {spec.id}) moved only {max(span, 0)} ticks between "
            f"its limits (need >= {min_range_ticks}): the joint is stuck or its encoder is "
            "not reading; fix it and run `robo calibrate` again"
        )
    if c.range_min < -TICKS or c.range_max > 2 * TICKS or span >= TICKS:
        raise RoboError(f"{where}: motor {spec.name!r} range {c.range_min}..{c.range_max} spans more "
                        "than one encoder turn; run `robo calibrate` again")
