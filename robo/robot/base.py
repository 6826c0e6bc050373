"""The one robot interface every robot (simulated now, hardware later) implements."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class Robot(ABC):
    """connect → (calibrate) → get_observation / send_action in a loop → disconnect.

    Joint values are in the task's joint units (radians, metres for sliding fingers), in the
    order of `motor_names`. Observations are LeRobot keys ("observation.state",
    "observation.images.<cam>").
    """

    robot_type: str = "robot"

    @property
    @abstractmethod
    def motor_names(self) -> list[str]: ...

    @property
    @abstractmethod
    def is_connected(self) -> bool: ...

    @property
    @abstractmethod
    def is_calibrated(self) -> bool: ...

    @abstractmethod
    def connect(self) -> None:
        """Open the bus and load the calibration file of this robot id if there is one."""

    @abstractmethod
    def calibrate(self) -> dict:
        """Run the calibration procedure, write the calibration file, return its content."""

    @abstractmethod
    def get_observation(self) -> dict[str, np.ndarray]: ...

    @abstractmethod
    def read_joints(self) -> np.ndarray:
        """Present joint positions, in the units and order of actions (what holding still sends)."""

    @abstractmethod
    def send_action(self, action: np.ndarray) -> np.ndarray:
        """Command absolute joint positions; returns what was actually sent (clipped, quantised)."""

    @abstractmethod
    def disconnect(self) -> None: ...

    def __enter__(self) -> Robot:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()
