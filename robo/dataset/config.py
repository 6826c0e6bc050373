"""Schemas of the `record`, `import`, `validate`, `annotate` and `stats` nodes (light: no pyarrow import)."""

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
    instructions_per_scene: int = param("episodes in groups of N that start from the same scene (the group's "
                                        "first seed), each told another goal (another cube, on pick_place_multi): "
                                        "the scene alone no longer says what to do, the instruction does; a "
                                        "retaken episode gets a scene of its own", min=1)
    realtime: bool = param("pace the loop to the wall clock (else as fast as the sim runs)")
    video_codec: str = param("camera videos: h264, or libsvtav1 (AV1, LeRobot's default)",
                             choices=("h264", "libx264", "libsvtav1"))
    max_file_mb: float = param("data and video files grow to at most this while recording, so saving an "
                               "episode costs the same however long the recording", min=0.1)


@dataclass
class ImportConfig(Schema):
    source: Optional[str] = param("the file or folder to import: a LeRobot v2.1 dataset folder, an ALOHA HDF5 "
                                  "file or folder of episode_*.hdf5, a robomimic HDF5 file (required)")
    layout: str = param("auto (detected from the source) | lerobot_v21 | aloha_hdf5 | robomimic_hdf5")
    fps: Optional[int] = param("frames per second of an HDF5 source (they store none); null: the layout's "
                               "(ALOHA 50, robomimic env_args control_freq or 20). A v2.1 folder keeps its own",
                               min=1)
    task: Optional[str] = param("the task of every episode whose source names none (v2.1 folders and robomimic "
                                "ep_meta lang name theirs); null: ALOHA the folder's name, robomimic env_args env_name")
    state_keys: Optional[list[str]] = param("HDF5 observation keys concatenated, in this order, into "
                                            "observation.state; null: ALOHA [qpos], robomimic every low-dim obs "
                                            "key in alphabetical order")
    cameras: Optional[dict[str, str]] = param("cameras to import, {source name: camera name} "
                                              "(observation.images.<camera name>); null: all, names kept")
    robot_type: Optional[str] = param("info.json robot_type; null: the source's (v2.1), aloha, or the "
                                      "robomimic env_args robot")
    overwrite: bool = param("replace an existing dataset at paths.raw_dataset (swapped in only once the import "
                            "succeeded)")
    video_codec: str = param("camera videos: h264, or libsvtav1 (AV1, LeRobot's default)",
                             choices=("h264", "libx264", "libsvtav1"))
    max_file_mb: float = param("data and video files grow to at most this; robo stats compacts them", min=0.1)

    def check(self) -> None:
        from robo.dataset.importers import LAYOUTS
        from robo.registry import suggest

        if self.layout != "auto" and self.layout not in LAYOUTS:
            raise Invalid("layout", f"unknown layout {self.layout!r}{suggest(self.layout, ('auto', *LAYOUTS))}")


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
