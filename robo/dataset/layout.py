"""LeRobot v3.0 folder layout: paths, info.json, Arrow schemas; durable writes go through robo.atomic."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robo import atomic
from robo.errors import RoboError

CODEBASE_VERSION = "v3.0"
INFO = "meta/info.json"
STATS = "meta/stats.json"
TASKS = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
EPISODES_FILE = "meta/episodes/chunk-000/file-000.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PER_FILE = 100  # rows per meta/episodes file: an append rewrites at most this many
# Hidden files robo keeps next to the LeRobot ones; LeRobot globs `*/*.parquet`, so never sees them.
JOURNAL = "meta/.robo_commit.json"
STAGING = ".staging"
# What a repair sets aside instead of deleting (no LeRobot glob matches it).
QUARANTINE = "quarantine"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_MB = 100
VIDEO_FILES_SIZE_MB = 200
# The per-episode metadata (JSON string) robo stores as an extra episodes column for `annotate`.
METADATA_COLUMN = "metadata"

DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}


def data_path(chunk: int, file: int) -> str:
    return DATA_PATH.format(chunk_index=chunk, file_index=file)


def episodes_path(chunk: int, file: int) -> str:
    return EPISODES_PATH.format(chunk_index=chunk, file_index=file)


def video_path(key: str, chunk: int, file: int) -> str:
    return VIDEO_PATH.format(video_key=key, chunk_index=chunk, file_index=file)


def next_file(chunk: int, file: int) -> tuple[int, int]:
    """The (chunk, file) after this one: a chunk folder holds at most CHUNKS_SIZE files."""
    file += 1
    if file >= CHUNKS_SIZE:
        return chunk + 1, 0
    return chunk, file


def video_keys(features: dict) -> list[str]:
    return [k for k, ft in features.items() if ft["dtype"] == "video"]


def data_keys(features: dict) -> list[str]:
    """Features stored as parquet columns (everything but videos and images)."""
    return [k for k, ft in features.items() if ft["dtype"] not in ("video", "image")]


def numeric_keys(features: dict) -> list[str]:
    return [k for k in data_keys(features) if features[k]["dtype"] not in ("string",)]


# ----------------------------------------------------------------------------- durable writes
def write_json_atomic(path: Path, obj: Any) -> None:
    atomic.write_json(path, obj)


def write_parquet_atomic(path: Path, table: pa.Table) -> None:
    with atomic.writing(path) as tmp:
        pq.write_table(table, tmp, compression="snappy")


def read_json(path: Path) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise RoboError(f"{path}: missing; is this a LeRobot v3.0 dataset folder?") from None
    except json.JSONDecodeError as e:
        raise RoboError(f"{path}: not valid JSON ({e}); the file is corrupt") from None


# ----------------------------------------------------------------------------- info.json
def make_info(fps: int, features: dict, robot_type: str | None, codec: str, pix_fmt: str = "yuv420p",
              data_mb: float = DATA_FILES_SIZE_MB, video_mb: float = VIDEO_FILES_SIZE_MB) -> dict:
    feats = {}
    for key, ft in features.items():
        ft = {"dtype": ft["dtype"], "shape": list(ft["shape"]), "names": ft.get("names")}
        if ft["dtype"] == "video":
            h, w, c = ft["shape"]
            ft["names"] = ft["names"] or ["height", "width", "channels"]
            ft["info"] = {
                "video.height": h, "video.width": w, "video.codec": codec_name(codec),
                "video.pix_fmt": pix_fmt, "video.is_depth_map": False, "video.fps": fps,
                "video.channels": c, "has_audio": False,
            }
        feats[key] = ft
    for key, ft in DEFAULT_FEATURES.items():
        feats.setdefault(key, dict(ft))
    has_video = bool(video_keys(feats))
    return {
        "codebase_version": CODEBASE_VERSION, "robot_type": robot_type, "total_episodes": 0,
        "total_frames": 0, "total_tasks": 0, "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": data_mb, "video_files_size_in_mb": video_mb, "fps": fps,
        "splits": {}, "data_path": DATA_PATH, "video_path": VIDEO_PATH if has_video else None,
        "features": feats,
    }


def codec_name(codec: str) -> str:
    """The codec name LeRobot records in info.json (the format, not the encoder library)."""
    return {"libsvtav1": "av1", "libaom-av1": "av1", "libx264": "h264", "h264": "h264"}.get(codec, codec)


# a feature key that names a folder (videos/<key>/...): letters, digits, _ . - and no ".."
PATH_KEY = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")


def check_path_keys(features: dict, where: str | Path) -> None:
    """Each video feature's key becomes a folder under videos/: one that could name a path outside
    the dataset (a '/', '..', a leading '.') is a one-line error naming it."""
    for key, ft in features.items():
        if isinstance(ft, dict) and ft.get("dtype") in ("video", "image") and (
                not PATH_KEY.match(str(key)) or ".." in str(key)):
            raise RoboError(f"{where}: feature key {key!r} cannot name a folder (videos/<key>/...): use letters, "
                            "digits, '_', '.' and '-' only, without '..'")


def check_version(info: dict, root: Path) -> None:
    check_path_keys(info.get("features") or {}, Path(root) / INFO)
    version = str(info.get("codebase_version", "?"))
    if version.startswith("v2") or version.startswith("v1"):
        raise RoboError(
            f"{root}: a LeRobot {version} dataset; robo reads v3.0 only. Convert it first with "
            "LeRobot's converter (python -m lerobot.datasets.v30.convert_dataset_v21_to_v30 --repo-id=...)"
        )
    if version != CODEBASE_VERSION:
        raise RoboError(f"{root / INFO}: codebase_version {version!r} is not {CODEBASE_VERSION!r}")


# ----------------------------------------------------------------------------- arrow <-> numpy
def arrow_type(ft: dict) -> pa.DataType:
    dtype, shape = ft["dtype"], list(ft["shape"])
    if dtype == "string":
        return pa.string()
    base = pa.from_numpy_dtype(np.dtype(dtype))
    if shape == [1]:
        return base
    t = base
    for n in reversed(shape):
        t = pa.list_(t, n)
    return t


def data_schema(features: dict) -> pa.Schema:
    return pa.schema([(k, arrow_type(features[k])) for k in data_keys(features)])


def to_arrow(values: np.ndarray, ft: dict) -> pa.Array:
    """A (N, *shape) numpy array as the column type of `ft` (fixed-size lists for vectors)."""
    typ = arrow_type(ft)
    if ft["dtype"] == "string":
        return pa.array([str(v) for v in values], type=typ)
    arr = np.ascontiguousarray(values, dtype=np.dtype(ft["dtype"]))
    if list(ft["shape"]) == [1]:
        return pa.array(arr.reshape(-1), type=typ)
    flat = pa.array(arr.reshape(-1))
    t = typ
    sizes = []
    while pa.types.is_fixed_size_list(t):
        sizes.append(t.list_size)
        t = t.value_type
    out = flat
    for n in reversed(sizes):
        out = pa.FixedSizeListArray.from_arrays(out, n)
    return out


def column_numpy(col: pa.ChunkedArray | pa.Array, ft: dict | None = None) -> np.ndarray:
    """A list / fixed-size-list / scalar column as a contiguous (N, *shape) numpy array."""
    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks() if col.num_chunks != 1 else col.chunk(0)
    n = len(col)
    typ = col.type
    if pa.types.is_string(typ) or pa.types.is_large_string(typ):
        return np.asarray(col.to_pylist(), dtype=object)
    shape: list[int] = []
    total = n
    while pa.types.is_list(typ) or pa.types.is_fixed_size_list(typ) or pa.types.is_large_list(typ):
        if col.null_count:
            raise ValueError("null entries in a list column")
        col = col.flatten()  # respects slicing, unlike .values
        size = typ.list_size if pa.types.is_fixed_size_list(typ) else (len(col) // total if total else 0)
        if total and len(col) != total * size:
            raise ValueError("ragged list column: rows of different lengths")
        shape.append(size)
        total *= size
        typ = typ.value_type
    values = col.to_numpy(zero_copy_only=False)
    out = values.reshape((n, *shape)) if shape else values
    if ft is not None and ft["dtype"] not in ("string",):
        out = out.astype(np.dtype(ft["dtype"]), copy=False)
    return np.ascontiguousarray(out)


# ----------------------------------------------------------------------------- copies
def link_or_copy(src: Path, dst: Path) -> str:
    """Hardlink `src` at `dst` (no bytes duplicated); copy when hardlinks are impossible."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    if dst.exists():
        dst.unlink()
    try:
        os.link(src, dst)
        return "link"
    except OSError:
        shutil.copy2(src, dst)
        return "copy"
