"""Schemas of the `validate`, `annotate` and `stats` config nodes (light: no pyarrow import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional


@dataclass
class ValidateConfig:
    dataset: str = "data/raw"  # the dataset folder to check (default ${paths.raw_dataset})
    check_videos: bool = True  # decode every video frame (count, timestamps, resolution)
    tolerance_s: float = 1e-4  # allowed timestamp error, seconds (LeRobot's tolerance_s)
    stats_rtol: float = 1e-4  # relative tolerance of stats.json min/max against the data
    # Calibration JSON to check joint limits against (conf: ${paths.calibration}/${robot.id}.json); null = skip
    calibration: Optional[str] = None
    calibration_margin: float = 0.0  # widen the calibrated ranges by this fraction of each range


@dataclass
class AnnotateConfig:
    source: str = "recorded"  # recorded | file | template
    file: Optional[str] = None  # source=file: YAML ({episode: task}) or CSV (episode,task)
    template: Optional[str] = None  # source=template: e.g. "go {side} around the obstacle"


@dataclass
class StatsConfig:
    image_samples_per_episode: int = 20  # frames per episode sampled for image stats
    bins: int = 4096  # histogram bins per dimension for the dataset-wide quantiles
