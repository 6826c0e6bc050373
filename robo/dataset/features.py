"""LeRobot feature entries (info.json `features`), built in one place; no heavy imports."""

from __future__ import annotations


def video_feature(height: int, width: int) -> dict:
    """The feature entry of an RGB camera stored as video (LeRobot's HWC shape and names)."""
    return {"dtype": "video", "shape": [int(height), int(width), 3], "names": ["height", "width", "channels"]}
