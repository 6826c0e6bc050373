"""Read a LeRobot v3.0 dataset: metadata, frames by global index, episodes, decoded video."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from robo import atomic
from robo.dataset import layout
from robo.dataset import meta as mt
from robo.errors import RoboError


class DatasetMeta:
    """info.json, tasks, episodes and stats of a dataset folder."""

    def __init__(self, root):
        self.root = Path(root)
        atomic.restore_dir(self.root)  # a swap a crash cut short left the dataset in .<name>.old
        if not (self.root / layout.INFO).exists():
            if (self.root / "meta" / "episodes.jsonl").exists():
                raise RoboError(f"{self.root}: a LeRobot v2.x dataset (meta/episodes.jsonl); convert it "
                                "to v3.0 with LeRobot's convert_dataset_v21_to_v30 first")
            raise RoboError(f"{self.root / layout.INFO}: missing; not a LeRobot dataset folder")
        self.info = layout.read_json(self.root / layout.INFO)
        layout.check_version(self.info, self.root)
        self.fps: int = int(self.info["fps"])
        self.features: dict = self.info["features"]
        self.tasks: list[str] = mt.read_tasks(self.root)
        self.episodes: list[dict] = mt.read_episodes(self.root)
        self.stats = mt.read_stats(self.root)
        self.video_keys = layout.video_keys(self.features)
        self.camera_keys = [k for k, f in self.features.items() if f["dtype"] in ("video", "image")]

    @property
    def total_episodes(self) -> int:
        return len(self.episodes)

    @property
    def total_frames(self) -> int:
        return int(sum(e["length"] for e in self.episodes))

    def episode(self, ep: int) -> dict:
        if not 0 <= ep < len(self.episodes):
            raise RoboError(f"{self.root}: no episode {ep} (the dataset has {len(self.episodes)})")
        return self.episodes[ep]

    def data_file(self, ep: int) -> Path:
        e = self.episode(ep)
        return self.root / layout.data_path(e["data/chunk_index"], e["data/file_index"])

    def video_file(self, ep: int, key: str) -> Path:
        e = self.episode(ep)
        return self.root / layout.video_path(key, e[f"videos/{key}/chunk_index"], e[f"videos/{key}/file_index"])

    def episode_metadata(self, ep: int) -> dict:
        raw = self.episode(ep).get(layout.METADATA_COLUMN)
        return json.loads(raw) if raw else {}


def load_columns(meta: DatasetMeta, keys: list[str] | None = None) -> dict[str, np.ndarray]:
    """The committed rows of every data file as contiguous numpy arrays ordered by `index`."""
    keys = keys or layout.data_keys(meta.features)
    files: list[Path] = []
    for ep in range(meta.total_episodes):
        f = meta.data_file(ep)
        if f not in files:
            files.append(f)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    indices: list[np.ndarray] = []
    for f in files:
        try:
            table = pq.read_table(f, columns=list(dict.fromkeys([*keys, "index"])))
        except FileNotFoundError:
            raise RoboError(f"{f}: data file missing") from None
        except Exception as e:  # noqa: BLE001 - arrow raises many types for corrupt files
            raise RoboError(f"{f}: unreadable parquet ({e})") from None
        for k in keys:
            parts[k].append(layout.column_numpy(table.column(k), meta.features.get(k)))
        indices.append(table.column("index").to_numpy())
    total = meta.total_frames
    if not indices:
        return {k: np.zeros(0) for k in keys}
    cols = {k: np.concatenate(v) for k, v in parts.items()}
    index = np.concatenate(indices)
    order = np.argsort(index, kind="stable")
    keep = order[index[order] < total]  # rows past the committed episodes are not part of it
    if len(keep) != total or not np.array_equal(index[keep], np.arange(total)):
        raise RoboError(f"{meta.root}: data files hold {len(keep)} committed rows with non-contiguous "
                        f"`index`; episodes say {total} frames (run robo validate)")
    if np.array_equal(keep, np.arange(total)):
        return cols
    return {k: np.ascontiguousarray(v[keep]) for k, v in cols.items()}


class LeRobotDataset:
    """Frame access by global index (`ds[i]`) and per-episode iteration; images as uint8 HWC."""

    def __init__(self, root, tolerance_s: float = 1e-4):
        self.meta = DatasetMeta(root)
        self.root = self.meta.root
        self.tolerance_s = tolerance_s
        self.columns = load_columns(self.meta)
        self.ep_from = np.asarray([e["dataset_from_index"] for e in self.meta.episodes], np.int64)
        self._readers: dict = {}

    def __len__(self) -> int:
        return self.meta.total_frames

    @property
    def num_episodes(self) -> int:
        return self.meta.total_episodes

    def episode_metadata(self, ep: int) -> dict:
        return self.meta.episode_metadata(ep)

    def episode_range(self, ep: int) -> tuple[int, int]:
        e = self.meta.episode(ep)
        return int(e["dataset_from_index"]), int(e["dataset_to_index"])

    def _row(self, i: int) -> dict:
        out = {}
        for k, col in self.columns.items():
            v = col[i]
            out[k] = v.item() if np.ndim(v) == 0 and k in layout.DEFAULT_FEATURES else v
        out["task"] = self.meta.tasks[int(out["task_index"])]
        return out

    def _reader(self, path: Path):
        from robo.dataset.video import FrameReader
        r = self._readers.get(path)
        if r is None:
            if not path.exists():
                raise RoboError(f"{path}: video file missing")
            r = self._readers[path] = FrameReader(path, self.meta.fps)
        return r

    def __getitem__(self, i: int) -> dict:
        i = int(i)
        if not 0 <= i < len(self):
            raise IndexError(f"frame {i} out of range 0..{len(self) - 1}")
        item = self._row(i)
        ep = int(item["episode_index"])
        for key in self.meta.video_keys:
            e = self.meta.episodes[ep]
            t = e[f"videos/{key}/from_timestamp"] + float(item["timestamp"])
            item[key] = self._reader(self.meta.video_file(ep, key)).frame_at(t, self.tolerance_s)
        return item

    def iter_episode(self, ep: int) -> Iterator[dict]:
        """The frames of one episode in order, videos decoded sequentially."""
        start, end = self.episode_range(ep)
        for i in range(start, end):
            yield self[i]

    def close(self) -> None:
        for r in self._readers.values():
            r.close()
        self._readers.clear()
