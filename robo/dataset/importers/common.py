"""What every layout's reader hands the writer (a Plan of checked Episodes), and the HDF5 helpers.

A layout's `scan(source, options)` reads only headers, shapes and metadata and raises a one-line
RoboError naming the file and the key on bad input, so a bad 40th episode fails before the first
one is encoded. `Episode.frames()` then yields the frames; it raises the same way on what only
decoding can show (a video shorter than its rows).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robo.errors import RoboError
from robo.registry import suggest

HDF5_SUFFIXES = (".hdf5", ".h5", ".hdf")
BLOCK = 32  # HDF5 image frames read per call: one read per chunk, never a whole episode in memory


@dataclass
class Episode:
    label: str  # where it came from (file, group), for errors and the episode metadata
    length: int
    metadata: dict
    frames: Callable[[], Iterator[tuple[dict, str]]]  # (frame for DatasetWriter.add_frame, task)


@dataclass
class Plan:
    layout: str
    fps: int
    features: dict  # user features as DatasetWriter.create takes them
    robot_type: str | None
    episodes: list[Episode] = field(default_factory=list)


def natural_key(name: str) -> list:
    """'episode_10' after 'episode_9', 'demo_10' after 'demo_9'."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def hdf5_files(folder: Path) -> list[Path]:
    """The HDF5 files of a folder in natural order (hidden ones, e.g. a copy in progress, left out)."""
    return sorted((p for p in folder.iterdir() if p.suffix in HDF5_SUFFIXES and not p.name.startswith(".")),
                  key=lambda p: natural_key(p.name))


def vector_feature(names: list[str]) -> dict:
    return {"dtype": "float32", "shape": [len(names)], "names": names}


def column_names(key: str, dim: int) -> list[str]:
    return [f"{key}_{i}" for i in range(dim)]


def pick_cameras(found: list[str], mapping: dict[str, str] | None, where: str) -> dict[str, str]:
    """{source camera: camera name} of the cameras to import (import.cameras; None: all, same names)."""
    if mapping is None:
        return {c: c for c in found}
    for name in mapping:
        if name not in found:
            hint = suggest(name, found) if found else " (the source has no cameras)"
            raise RoboError(f"{where}: import.cameras names camera {name!r}, not in the source{hint}")
    return {str(k): str(v) for k, v in mapping.items()}


def h5py():
    """h5py, imported on first use: only the HDF5 layouts need it (the `hdf5` extra)."""
    try:
        import h5py
    except ImportError:
        raise RoboError("reading HDF5 needs h5py: pip install -e '.[hdf5]' (bash scripts/setup.sh dev installs "
                        "it)") from None
    return h5py


def open_h5(path: Path) -> Any:
    try:
        return h5py().File(path, "r")
    except OSError as e:
        raise RoboError(f"{path}: not a readable HDF5 file ({str(e).splitlines()[0]})") from None


def dataset(f: Any, key: str, path: Path) -> Any:
    """The HDF5 dataset at `key`; one line naming the file and the key when it is missing."""
    h5 = h5py()
    node = f.get(key)
    if node is None:
        raise RoboError(f"{path}: {key} missing")
    if not isinstance(node, h5.Dataset):
        raise RoboError(f"{path}: {key} is a group, expected an array")
    return node


def rows_of(ds: Any, key: str, path: Path, ndim: tuple[int, ...]) -> int:
    if ds.ndim not in ndim:
        raise RoboError(f"{path}: {key} has shape {ds.shape}, expected {' or '.join(f'{n}-D' for n in ndim)}")
    return int(ds.shape[0])


def image_shape(ds: Any, key: str, path: Path) -> tuple[int, int]:
    """(height, width) of a (T, H, W, 3) uint8 image array."""
    if ds.ndim != 4 or ds.shape[-1] != 3 or ds.dtype != np.uint8:
        raise RoboError(f"{path}: {key} is {ds.dtype} {ds.shape}, expected uint8 (frames, height, width, 3)")
    return int(ds.shape[1]), int(ds.shape[2])


def same_rows(path: Path, where: str, lengths: dict[str, int]) -> int:
    """The common row count of `lengths` ({key: rows}); one line naming both keys if they differ."""
    (first, n), *rest = lengths.items()
    for key, m in rest:
        if m != n:
            raise RoboError(f"{path}: {where}{first} has {n} rows, {key} has {m}")
    return n


def as_matrix(values: np.ndarray) -> np.ndarray:
    """(T,) or (T, D) numeric -> float32 (T, D)."""
    values = np.asarray(values)
    return values.reshape(len(values), -1).astype(np.float32, copy=False)


def image_blocks(ds: Any, length: int) -> Iterator[np.ndarray]:
    """Frames of a (T, H, W, 3) HDF5 array one by one, read BLOCK at a time."""
    for start in range(0, length, BLOCK):
        yield from ds[start:min(start + BLOCK, length)]
