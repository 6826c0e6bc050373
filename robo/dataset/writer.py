"""Streaming, crash-safe LeRobot v3.0 writer.

Frames stream in with `add_frame`; camera images go through a bounded queue to a background
thread that encodes the episode into a staging MP4 under `<root>/.staging/`. `save_episode`
commits durably, in this order: a journal (meta/.robo_commit.json), the video files (old
episodes + this one remuxed into a temporary file, fsync, rename), the data parquet (same),
the tasks, then the episodes parquet — the commit point — then stats.json and info.json, and
the journal is removed. Every file is replaced atomically, so a SIGKILL while recording loses
only the episode in progress (staging files are ignored by readers); a kill inside the few
milliseconds of a save leaves the journal, and `DatasetWriter.open` rolls the dataset back or
forward to its committed episodes (truncating data/video files, deleting unreferenced ones).
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import shutil
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robo import atomic
from robo.dataset import layout
from robo.dataset import meta as mt
from robo.dataset import statistics as st
from robo.dataset import video as vid
from robo.errors import RoboError

AUTO_KEYS = tuple(layout.DEFAULT_FEATURES)
MB = 1024 * 1024


class _Encoder(threading.Thread):
    """Background thread: encodes queued frames per camera and histograms them for stats."""

    def __init__(self, writer: DatasetWriter, maxsize: int):
        super().__init__(name="robo-video-encoder", daemon=True)
        self.w = writer
        self.q: queue.Queue = queue.Queue(maxsize=maxsize)
        self.error: BaseException | None = None
        self.encoders: dict[str, vid.EpisodeEncoder] = {}
        self.hist: dict[str, np.ndarray] = {}
        self.result: dict = {}

    def run(self) -> None:
        while True:
            kind, payload = self.q.get()
            try:
                if kind == "stop":  # files of an episode a failure cut short: closed, whatever state they are in
                    for e in self.encoders.values():
                        with contextlib.suppress(Exception):
                            e.close()
                    return
                if self.error is not None:
                    continue
                if kind == "frame":
                    self._frame(payload)
                elif kind == "end":
                    self.result = {k: (e.path, e.close()) for k, e in self.encoders.items()}
                    self.result["_hist"] = self.hist
                    self.encoders, self.hist = {}, {}
                elif kind == "discard":
                    for e in self.encoders.values():
                        e.close()
                        e.path.unlink(missing_ok=True)
                    self.encoders, self.hist = {}, {}
            except BaseException as e:  # noqa: BLE001 - reported to the caller's thread
                self.error = e
            finally:
                if kind in ("end", "discard"):
                    payload.set()

    def _frame(self, images: dict[str, np.ndarray]) -> None:
        for key, img in images.items():
            enc = self.encoders.get(key)
            if enc is None:
                h, w, _ = img.shape
                path = self.w.root / layout.STAGING / f"{key}.mp4"
                path.unlink(missing_ok=True)
                enc = self.encoders[key] = vid.EpisodeEncoder(
                    path, w, h, self.w.fps, self.w.codec, crf=self.w.crf, gop=self.w.gop)
                self.hist[key] = np.zeros((img.shape[2], 256), np.int64)
            enc.encode(img)
            self.hist[key] += st.channel_histogram(img)


class DatasetWriter:
    """Writes a LeRobot v3.0 dataset episode by episode (see the module docstring)."""

    def __init__(self, root: Path, info: dict, codec: str, crf: int, gop: int, queue_frames: int,
                 max_file_mb: float | None = None, lock=None):
        self.root = Path(root)
        self._lock = lock  # the dataset's writer lock (robo.lock), held until close()
        # While recording, files grow to at most max_file_mb: a save rewrites or remuxes only the
        # current file, so its cost is bounded whatever the dataset's size. LeRobot's sizes in
        # info.json (100 / 200 MB) are upper bounds of the format, kept as they are.
        self.max_file_mb = max_file_mb
        self.info = info
        self.fps = int(info["fps"])
        self.features = info["features"]
        self.codec, self.crf, self.gop = codec, crf, gop
        self.video_keys = layout.video_keys(self.features)
        self.user_keys = [k for k in self.features if k not in AUTO_KEYS]
        self.data_keys = layout.data_keys(self.features)
        self.tasks: list[str] = mt.read_tasks(self.root)
        self.episodes: list[dict] = mt.read_episodes(self.root)
        # dataset-wide stats, combined episode by episode (aggregating every row per save grows)
        self._totals = mt.aggregate_stats(self.episodes) if self.episodes else {}
        self._blocked_s = 0.0
        self._blocked_count = 0
        self._warned = False
        self._load_file_state()
        self._reset_buffer()
        self._encoder = _Encoder(self, queue_frames)
        self._encoder.start()
        self._closed = False
        self._failed: str | None = None
        # Only MP4s robo encoded with these settings are extended: episodes of a file another
        # tool wrote (other encoder parameters in its header) go to a new file.
        self._own_video = {k: bool(info.get("robo")) for k in self.video_keys}

    # ------------------------------------------------------------------ construction
    @classmethod
    def create(cls, root, fps: int, features: dict, robot_type: str | None = None,
               video_codec: str = "libsvtav1", crf: int = 30, gop: int = 2,
               data_files_size_in_mb: float = layout.DATA_FILES_SIZE_MB,
               video_files_size_in_mb: float = layout.VIDEO_FILES_SIZE_MB,
               queue_frames: int = 64, max_file_mb: float | None = None) -> DatasetWriter:
        root = Path(root)
        lock = _lock(root)
        if root.exists() and any(root.iterdir()):
            _unlock(lock)
            raise RoboError(f"{root}: exists and is not empty; delete it or resume with DatasetWriter.open")
        vid.encoder_options(video_codec, crf, gop)  # rejects unknown codecs early
        try:
            layout.check_path_keys(features, root)
        except RoboError:
            _unlock(lock)
            raise
        for key, ft in features.items():
            if ft.get("dtype") == "image":
                raise RoboError(f"feature {key!r}: dtype 'image' is not supported; use 'video'")
            if "dtype" not in ft or "shape" not in ft:
                raise RoboError(f"feature {key!r}: needs 'dtype' and 'shape'")
        info = layout.make_info(fps, features, robot_type, video_codec,
                                data_mb=data_files_size_in_mb, video_mb=video_files_size_in_mb)
        root.mkdir(parents=True, exist_ok=True)
        info["robo"] = {"video_codec": video_codec, "crf": crf, "gop": gop}
        layout.write_json_atomic(root / layout.INFO, info)
        return cls._locked(lock, root, info, video_codec, crf, gop, queue_frames, max_file_mb)

    @classmethod
    def open(cls, root, queue_frames: int = 64, max_file_mb: float | None = None) -> DatasetWriter:
        """Resume: repair an interrupted save, then append after the committed episodes."""
        root = Path(root)
        atomic.restore_dir(root)  # a swap a crash cut short left the dataset in .<name>.old
        info = layout.read_json(root / layout.INFO)
        layout.check_version(info, root)
        lock = _lock(root)  # before the repair: it writes
        opts = info.get("robo", {})
        # A dataset another tool wrote: encode like its videos (new files, see _commit_video).
        recorded = {(ft.get("info") or {}).get("video.codec") for ft in info["features"].values()
                    if ft["dtype"] == "video"}
        default = "h264" if recorded == {"h264"} else "libsvtav1"
        codec = opts.get("video_codec", default)
        try:
            recover(root)
        except BaseException:
            _unlock(lock)
            raise
        info = layout.read_json(root / layout.INFO)
        return cls._locked(lock, root, info, codec, int(opts.get("crf", 30)), int(opts.get("gop", 2)), queue_frames,
                           max_file_mb)

    @classmethod
    def _locked(cls, lock: Path, *args) -> DatasetWriter:
        """The writer, holding `lock`; if building it fails, the lock goes with the error."""
        try:
            return cls(*args, lock=lock)
        except BaseException:
            _unlock(lock)
            raise

    def _load_file_state(self) -> None:
        """Where the next episode goes: the last data/video files and what they already hold."""
        last = self.episodes[-1] if self.episodes else None
        self.total_frames = int(last["dataset_to_index"]) if last else 0
        self.data_file = (last["data/chunk_index"], last["data/file_index"]) if last else None
        self.data_table: pa.Table | None = None
        if self.data_file is not None:
            self.data_table = pq.read_table(self.root / layout.data_path(*self.data_file))
        self.video_file: dict[str, tuple[int, int] | None] = {}
        self.video_frames: dict[str, int] = {}
        for key in self.video_keys:
            if last is None:
                self.video_file[key], self.video_frames[key] = None, 0
                continue
            loc = (last[f"videos/{key}/chunk_index"], last[f"videos/{key}/file_index"])
            self.video_file[key] = loc
            self.video_frames[key] = sum(
                int(r["length"]) for r in self.episodes
                if (r[f"videos/{key}/chunk_index"], r[f"videos/{key}/file_index"]) == loc)

    def _reset_buffer(self) -> None:
        self._buf: dict[str, list] = {k: [] for k in self.user_keys if k not in self.video_keys}
        self._timestamps: list[float] = []
        self._frame_tasks: list[str] = []

    # ------------------------------------------------------------------ streaming
    @property
    def num_episodes(self) -> int:
        return len(self.episodes)

    @property
    def episode_frames(self) -> int:
        """Frames added to the episode in progress."""
        return len(self._timestamps)

    def add_frame(self, frame: dict, task: str, timestamp: float | None = None) -> None:
        """Buffer one frame; camera images go to the encoder (blocks only if its queue is full)."""
        self._check_alive()
        missing = [k for k in self.user_keys if k not in frame]
        extra = [k for k in frame if k not in self.features]
        if missing or extra:
            raise RoboError(f"add_frame: missing features {missing} / unknown keys {extra}; "
                            f"expected {self.user_keys}")
        images = {}
        for key in self.user_keys:
            ft = self.features[key]
            value = np.asarray(frame[key])
            if ft["dtype"] == "video":
                if value.dtype != np.uint8 or list(value.shape) != list(ft["shape"]):
                    raise RoboError(f"add_frame: {key} must be uint8 {tuple(ft['shape'])}, "
                                    f"got {value.dtype} {value.shape}")
                images[key] = np.array(value, copy=True)  # the caller may reuse its buffer
            else:
                if ft["dtype"] == "string":
                    self._buf[key].append(str(frame[key]))
                    continue
                shape = tuple(ft["shape"])
                if value.size != int(np.prod(shape)):
                    raise RoboError(f"add_frame: {key} has shape {value.shape}, info.json says {shape}")
                self._buf[key].append(np.array(value, dtype=ft["dtype"]).reshape(shape))
        n = len(self._timestamps)
        self._timestamps.append(n / self.fps if timestamp is None else float(timestamp))
        self._frame_tasks.append(str(task))
        if images:
            self._put(("frame", images))

    def _put(self, item) -> None:
        try:
            self._encoder.q.put_nowait(item)
        except queue.Full:
            t0 = time.perf_counter()
            self._encoder.q.put(item)
            self._blocked_s += time.perf_counter() - t0
            self._blocked_count += 1
            if not self._warned:
                self._warned = True
                from robo.console import warn
                warn("dataset writer: encoder queue full, add_frame is waiting for video encoding "
                     "(see queue_state())")

    def queue_state(self) -> dict:
        q = self._encoder.q
        return {"size": q.qsize(), "maxsize": q.maxsize, "blocked_s": round(self._blocked_s, 6),
                "blocked_count": self._blocked_count}

    def _sync_encoder(self, kind: str) -> dict:
        done = threading.Event()
        self._put((kind, done))
        done.wait()
        self._check_alive()
        return self._encoder.result

    def _check_alive(self) -> None:
        if self._closed:
            raise RoboError("DatasetWriter is closed")
        if self._failed:
            raise RoboError(f"{self.root}: this writer cannot be used after {self._failed}; reopen the dataset "
                            "(record.resume=true) to repair it")
        err = self._encoder.error
        if err is not None:
            raise RoboError(f"video encoding failed: {err}") from err

    def discard_episode(self) -> None:
        self._sync_encoder("discard")
        self._reset_buffer()

    # ------------------------------------------------------------------ commit
    def save_episode(self, metadata: dict | None = None) -> int:
        """Commit the episode in progress durably; returns its episode index."""
        n = len(self._timestamps)
        if n == 0:
            raise RoboError("save_episode: no frames were added")
        try:
            meta_json = json.dumps(metadata or {}, sort_keys=True)
        except TypeError as e:
            raise RoboError(f"save_episode: metadata is not JSON-serialisable ({e})") from None
        encoded = self._sync_encoder("end") if self.video_keys else {}
        ep = len(self.episodes)
        ep_tasks = list(dict.fromkeys(self._frame_tasks))
        new_tasks = [t for t in ep_tasks if t not in self.tasks]
        tasks = self.tasks + new_tasks
        task_ids = {t: i for i, t in enumerate(tasks)}
        start = self.total_frames
        columns = {k: np.stack(v) if self.features[k]["dtype"] != "string" else np.asarray(v, object)
                   for k, v in self._buf.items()}
        columns.update({
            "timestamp": np.asarray(self._timestamps, np.float32),
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, ep, np.int64),
            "index": np.arange(start, start + n, dtype=np.int64),
            "task_index": np.asarray([task_ids[t] for t in self._frame_tasks], np.int64),
        })
        ep_stats = {k: st.array_stats(columns[k]) for k in layout.numeric_keys(self.features)}
        for key in self.video_keys:
            _path, frames = encoded[key]
            if frames != n:
                raise RoboError(f"episode {ep}: {key} encoded {frames} frames for {n} rows")
            ep_stats[key] = st.image_stats(encoded["_hist"][key], n)

        row: dict = {"episode_index": ep, "tasks": ep_tasks, "length": n}
        try:
            rows = self._commit(ep, row, encoded, columns, tasks, new_tasks, start, meta_json, ep_stats)
        except BaseException as exc:
            # The in-memory file state may be ahead of the disk now: refuse further use. The
            # committed episodes are intact; DatasetWriter.open repairs the rest.
            self._failed = f"saving episode {ep} failed ({type(exc).__name__}: {exc})"
            if not isinstance(exc, Exception):  # Ctrl-C stays Ctrl-C: the caller's interrupt handling runs
                raise
            raise RoboError(f"{self.root}: {self._failed}; the episodes saved before are intact: reopen the "
                            "dataset (record.resume=true) to repair it and go on") from exc
        self.episodes, self.tasks, self.total_frames = rows, tasks, start + n
        self._reset_buffer()
        return ep

    def _commit(self, ep, row, encoded, columns, tasks, new_tasks, start, meta_json, ep_stats) -> list[dict]:
        """The durable part of save_episode; returns the committed episode rows."""
        n = len(self._timestamps)
        layout.write_json_atomic(self.root / layout.JOURNAL, {"episode_index": ep, "time": time.time()})
        self._fault("journal", ep)
        for key in self.video_keys:
            row.update(self._commit_video(key, encoded[key][0], n))
        self._fault("videos", ep)
        row.update(self._commit_data(columns))
        self._fault("data", ep)
        if new_tasks:
            mt.write_tasks(self.root, tasks)
        row.update({"dataset_from_index": start, "dataset_to_index": start + n, layout.METADATA_COLUMN: meta_json})
        row.update(st.flatten_episode_stats(ep_stats))
        rows = mt.write_episodes(self.root, [*self.episodes, row], changed_from=ep)  # the commit point
        self._fault("episodes", ep)
        totals = dict(self._totals)
        for key, value in ep_stats.items():
            totals[key] = st.aggregate([totals[key], value]) if key in totals else value
        mt.write_stats(self.root, totals)
        self._totals = totals
        self.info = mt.refresh_info(self.info, rows, len(tasks))
        # From now on the last video files are robo's own (see _own_video).
        self.info.setdefault("robo", {"video_codec": self.codec, "crf": self.crf, "gop": self.gop})
        layout.write_json_atomic(self.root / layout.INFO, self.info)
        (self.root / layout.JOURNAL).unlink(missing_ok=True)
        return rows

    def _commit_video(self, key: str, staged: Path, n: int) -> dict:
        loc, frames = self.video_file[key], self.video_frames[key]
        limit = self._limit("video_files_size_in_mb")
        if loc is not None and (not self._own_video[key]
                                or (self.root / layout.video_path(key, *loc)).stat().st_size >= limit):
            loc, frames = layout.next_file(*loc), 0
            self._own_video[key] = True
        loc = loc or (0, 0)
        dst = self.root / layout.video_path(key, *loc)
        dst.parent.mkdir(parents=True, exist_ok=True)
        if frames == 0:
            atomic.commit(staged, dst)
        else:
            tmp = atomic.tmp_path(dst)
            vid.concat_videos([(dst, frames), (staged, n)], tmp, self.fps)
            atomic.commit(tmp, dst)
            staged.unlink(missing_ok=True)
        self.video_file[key], self.video_frames[key] = loc, frames + n
        return {f"videos/{key}/chunk_index": loc[0], f"videos/{key}/file_index": loc[1],
                f"videos/{key}/from_timestamp": frames / self.fps,
                f"videos/{key}/to_timestamp": (frames + n) / self.fps}

    def _commit_data(self, columns: dict[str, np.ndarray]) -> dict:
        schema = layout.data_schema(self.features)
        table = pa.Table.from_arrays([layout.to_arrow(columns[k], self.features[k]) for k in schema.names],
                                     schema=schema)
        loc = self.data_file
        limit = self._limit("data_files_size_in_mb")
        if loc is not None and (self.root / layout.data_path(*loc)).stat().st_size >= limit:
            loc, self.data_table = layout.next_file(*loc), None
        loc = loc or (0, 0)
        if self.data_table is not None:
            table = pa.concat_tables([self.data_table.cast(schema), table])
        layout.write_parquet_atomic(self.root / layout.data_path(*loc), table)
        self.data_file, self.data_table = loc, table
        return {"data/chunk_index": loc[0], "data/file_index": loc[1]}

    def _limit(self, key: str) -> float:
        """Bytes a file may reach before the next episode starts a new one."""
        mb = float(self.info[key])
        return (min(mb, self.max_file_mb) if self.max_file_mb else mb) * MB

    def _fault(self, step: str, ep: int) -> None:
        """A crash point of the crash tests (robo/faults.py: ROBO_TEST_FAULTS=writer.<step>:<episode>)."""
        from robo.faults import crash

        crash(f"writer.{step}", ep)

    # ------------------------------------------------------------------ close
    def close(self) -> None:
        """Drop an unsaved episode, stop the encoder, remove staging files, release the lock: every
        step runs whatever the one before did (an encoder that failed on a full disk, say), and the
        first failure is raised once all are done."""
        if self._closed:
            return
        first: BaseException | None = None
        steps = [self.discard_episode] if self._timestamps and not self._failed else []
        steps += [self._stop_encoder, lambda: shutil.rmtree(self.root / layout.STAGING, ignore_errors=True)]
        for step in steps:
            try:
                step()
            except BaseException as exc:  # noqa: BLE001 - the next steps run all the same
                first = first or exc
        self._closed = True
        if self._lock is not None:
            _unlock(self._lock)
            self._lock = None
        if first is not None:
            raise first

    def _stop_encoder(self) -> None:
        self._encoder.q.put(("stop", None))
        self._encoder.join()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _lock(root: Path) -> Path:
    """Take the dataset's writer lock; DatasetWriter.close releases it."""
    from robo.lock import acquire

    return acquire(root, "dataset")


def _unlock(lock: Path) -> None:
    from robo.lock import release

    release(lock)


def recover(root: Path) -> dict:
    """Bring a dataset back to its committed episodes after a crash; returns what was done.

    Nothing is deleted: temporary and staging files, files no episode references, and the
    original of every file cut back to its committed prefix move to `quarantine/<time>/` inside
    the dataset (LeRobot's globs and robo's readers never look there; `robo validate` reports it,
    `validate.clear_quarantine=true` empties it), with `repair.json` saying what was done.
    """
    root = Path(root)
    fixed: dict[str, list] = {"truncated": [], "quarantined": []}
    info = layout.read_json(root / layout.INFO)
    rows = mt.read_episodes(root)
    tasks = mt.read_tasks(root)
    aside = Quarantine(root)
    if (root / layout.STAGING).exists():
        for path in sorted((root / layout.STAGING).rglob("*")):
            if path.is_file():
                aside.move(path, fixed)
        shutil.rmtree(root / layout.STAGING, ignore_errors=True)
    for tmp in sorted(p for p in root.rglob(".*.tmp") if layout.QUARANTINE not in p.relative_to(root).parts):
        aside.move(tmp, fixed)
    # Data files: keep only rows of committed episodes; unreferenced files move aside.
    keep_rows: dict[str, int] = {}
    for r in rows:
        p = layout.data_path(r["data/chunk_index"], r["data/file_index"])
        keep_rows[p] = keep_rows.get(p, 0) + int(r["length"])
    for path in sorted((root / "data").glob("*/*.parquet")):
        rel = str(path.relative_to(root))
        if rel not in keep_rows:
            aside.move(path, fixed)
        elif pq.read_metadata(path).num_rows > keep_rows[rel]:
            table = pq.read_table(path)
            aside.copy(path, fixed)
            layout.write_parquet_atomic(path, table.slice(0, keep_rows[rel]))
            fixed["truncated"].append(rel)
    # Video files: same, by frame count (remux the committed prefix).
    for key in layout.video_keys(info["features"]):
        keep: dict[str, int] = {}
        for r in rows:
            p = layout.video_path(key, r[f"videos/{key}/chunk_index"], r[f"videos/{key}/file_index"])
            keep[p] = keep.get(p, 0) + int(r["length"])
        for path in sorted((root / "videos" / key).glob("*/*.mp4")):
            rel = str(path.relative_to(root))
            if rel not in keep:
                aside.move(path, fixed)
            elif vid.probe(path)["frames"] > keep[rel]:
                aside.copy(path, fixed)
                tmp = atomic.tmp_path(path)
                vid.concat_videos([(path, keep[rel])], tmp, int(info["fps"]))
                atomic.commit(tmp, path)
                fixed["truncated"].append(rel)
    used = {t for r in rows for t in r["tasks"]}
    if any(t not in used for t in tasks):  # a task written by the interrupted save only
        kept = [t for t in tasks if t in used]
        if kept != tasks[: len(kept)]:
            raise RoboError(f"{root / layout.TASKS}: unused tasks in the middle; cannot repair")
        mt.write_tasks(root, kept)
        tasks = kept
    if rows:
        mt.write_stats(root, mt.aggregate_stats(rows))
    new_info = mt.refresh_info(info, rows, len(tasks))
    if new_info != info:
        layout.write_json_atomic(root / layout.INFO, new_info)
    (root / layout.JOURNAL).unlink(missing_ok=True)
    aside.close(fixed)
    return fixed


class Quarantine:
    """A folder `quarantine/<time>/` of the dataset that receives what a repair sets aside."""

    def __init__(self, root: Path):
        self.root = root
        # to the microsecond, and never an existing one: two repairs never share a folder
        stamp = time.strftime("%Y%m%d-%H%M%S") + f".{time.time_ns() // 1000 % 1_000_000:06d}"
        folder, n = root / layout.QUARANTINE / stamp, 1
        while folder.exists():
            n += 1
            folder = root / layout.QUARANTINE / f"{stamp}-{n}"
        self.folder = folder

    def _target(self, path: Path) -> Path:
        target = self.folder / path.relative_to(self.root)
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def move(self, path: Path, fixed: dict) -> None:
        os.replace(path, self._target(path))
        fixed["quarantined"].append(str(path.relative_to(self.root)))

    def copy(self, path: Path, fixed: dict) -> None:
        shutil.copy2(path, self._target(path))
        fixed["quarantined"].append(str(path.relative_to(self.root)))

    def close(self, fixed: dict) -> None:
        if not self.folder.exists():
            return
        atomic.write_json(self.folder / "repair.json", {"time": time.time(), **fixed})
        atomic.fsync_tree(self.folder)
        from robo.console import warn

        warn(f"{self.root}: repaired an interrupted save; {len(fixed['quarantined'])} file(s) "
                      f"set aside in {self.folder.relative_to(self.root)}/ (see repair.json)")
