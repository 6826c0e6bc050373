"""Schemas of the `record`, `validate`, `annotate` and `stats` nodes (light: no pyarrow import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from robo.config.schema import Invalid, Schema, param


@dataclass
class RecordConfig(Schema):
    episodes: int = param("episodes THIS run records; with resume=true, N MORE are appended", min=1)
    seed: int = param("base seed: episode k, take a gets SeedSequence([seed, k, a])")
    resume: bool = param("append to the dataset at paths.raw_dataset instead of creating it")
    overwrite: bool = param("delete an existing dataset at paths.raw_dataset first")
    discard_failed: bool = param("drop failed expert takes and record the episode again")
    max_attempts: int = param("takes per episode before giving up with an error", min=1)
    realtime: bool = param("pace the loop to the wall clock (else as fast as the sim runs)")
    video_codec: str = param("camera videos: h264, or libsvtav1 (AV1, LeRobot's default)",
                             choices=("h264", "libx264", "libsvtav1"))
    max_file_mb: float = param("data and video files grow to at most this while recording, so saving an "
                               "episode costs the same however long the recording", min=0.1)


@dataclass
class ValidateConfig(Schema):
    dataset: str = param("the dataset folder to check")
    check_videos: bool = param("decode every video frame (count, timestamps, resolution vs. data)")
    tolerance_s: float = param("allowed timestamp error in seconds (LeRobot's tolerance_s)", min=0.0)
    stats_rtol: float = param("relative tolerance of meta/stats.json min/max against the data", min=0.0)
    calibration: Optional[str] = param("calibration JSON for the joint-limit check (from robo calibrate); "
                                       "null: skip")
    calibration_margin: float = param("widen each calibrated range by this fraction of it", min=0.0)
    clear_quarantine: bool = param("after reporting it, delete the dataset's quarantine/ (files a repair set "
                                   "aside); the one write validate ever makes")


@dataclass
class AnnotateConfig(Schema):
    source: str = param("where tasks come from: recorded (keep them) | file | template",
                        choices=("recorded", "file", "template"))
    file: Optional[str] = param("source=file: YAML ({episode: task}) or CSV (header episode,task); "
                                "unlisted episodes keep their task")
    templates: Optional[list[str]] = param("source=template: format strings over episode metadata, e.g. "
                                           "['go {side} around the obstacle', ...]; each episode gets one of "
                                           "them (by a hash of its index)")


    def check(self) -> None:
        from robo.dataset.instructions import template_fields

        for template in self.templates or []:
            try:
                template_fields(template)
            except ValueError as exc:
                raise Invalid("templates", str(exc)) from None


@dataclass
class StatsConfig(Schema):
    image_samples_per_episode: int = param("frames per episode sampled for the per-channel image stats", min=1)
    bins: int = param("histogram bins per dimension for the dataset-wide quantiles", min=2)
    compact: bool = param("merge the recording's small files into files of LeRobot's sizes (info.json's "
                          "data_files_size_in_mb / video_files_size_in_mb); false: hardlink them as they are")
