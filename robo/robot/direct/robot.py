"""The `direct` robot: actions go to the task env's `step` unchanged, observations come from it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robo.errors import RoboError
from robo.robot import calibration as calib
from robo.robot.base import Robot


class DirectRobot(Robot):
    """A simulated robot without a motor bus: the env's action space is the robot's.

    `calibrate` writes a calibration file with no motors, so the DAG's calibrate → record edge
    is the same for every robot; nothing reads offsets from it.
    """

    def __init__(self, cfg, env, calibration_dir: str | Path):
        self.cfg = cfg
        self.id = str(cfg.id)
        self.env = env
        self.robot_type = getattr(env, "robot_type", "sim")
        self.calibration_file = calib.calibration_path(calibration_dir, self.id)
        self.last_obs: dict | None = None
        self.last_info: dict = {}
        self.terminated = False
        self.truncated = False
        self._connected = False

    @property
    def motor_names(self) -> list[str]:
        return list(self.env.joints)

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_calibrated(self) -> bool:
        return True  # nothing to calibrate

    def connect(self) -> None:
        self._connected = True
        if self.last_obs is None:
            self.reset(seed=0)

    def require_calibration(self) -> None:
        """Nothing to check: the env's actuators take its actions as they are."""

    def calibrate(self, **_: object) -> dict:
        from robo import atomic

        doc = {"robot_id": self.id, "robot": "direct", "motors": {}}
        atomic.write_json(self.calibration_file, doc)
        return doc

    def get_observation(self) -> dict[str, np.ndarray]:
        self._check()
        return dict(self.last_obs)

    def read_joints(self) -> np.ndarray:
        """The action that holds the robot where it is (the env says: joint targets or a zero delta)."""
        self._check()
        return np.asarray(self.env.hold_action(), dtype=np.float32)

    def send_action(self, action: np.ndarray) -> np.ndarray:
        self._check()
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        low, high = self.env.action_space.low, self.env.action_space.high
        sent = np.clip(action, low, high).astype(np.float32)
        self.last_obs, _, self.terminated, self.truncated, self.last_info = self.env.step(sent)
        return sent

    def disconnect(self) -> None:
        self._connected = False

    def reset(self, seed: int | None = None, options: dict | None = None) -> dict:
        """Start an episode of the task; returns the env's info (episode metadata)."""
        self.last_obs, self.last_info = self.env.reset(seed=seed, options=options)
        self.terminated = self.truncated = False
        return self.last_info

    def _check(self) -> None:
        if not self._connected:
            raise RoboError(f"robot {self.id!r} is not connected")
