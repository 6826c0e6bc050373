"""LeRobot feature keys and feature entries (info.json `features`), spelled out once; no heavy imports."""

from __future__ import annotations

IMAGE_PREFIX = "observation.images."
STATE = "observation.state"
ENV_STATE = "observation.environment_state"
STATE_KEYS = (STATE, ENV_STATE)
ACTION = "action"
PAD_SUFFIX = "_is_pad"


def image_key(camera: str) -> str:
    """The feature key of a camera: 'top' -> 'observation.images.top' (full keys pass through)."""
    return camera if camera.startswith(IMAGE_PREFIX) else IMAGE_PREFIX + camera


def is_image(key: str) -> bool:
    return key.startswith(IMAGE_PREFIX)


def camera_name(key: str) -> str:
    return key[len(IMAGE_PREFIX):] if is_image(key) else key


def video_feature(height: int, width: int) -> dict:
    """The feature entry of an RGB camera stored as video (LeRobot's HWC shape and names)."""
    return {"dtype": "video", "shape": [int(height), int(width), 3], "names": ["height", "width", "channels"]}
