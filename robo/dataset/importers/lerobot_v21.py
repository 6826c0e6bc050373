"""LeRobot v2.1 (and v2.0) folders: one parquet and one MP4 per camera per episode.

    meta/info.json        codebase_version v2.1, fps, features, data_path, video_path, chunks_size
    meta/episodes.jsonl   {"episode_index", "tasks", "length"} per line
    meta/tasks.jsonl      {"task_index", "task"} per line
    data/chunk-000/episode_000000.parquet            every non-video feature, task_index
    videos/chunk-000/<video_key>/episode_000000.mp4  one per camera

Features keep their keys, dtypes, shapes and names; frames keep their task (by task_index).
Videos are decoded and re-encoded by the writer (import.video_codec). Episodes are renumbered
0..N-1 in episodes.jsonl order; timestamps become frame_index / fps, as the re-encoded videos are.
"""

from __future__ import annotations

import json
from pathlib import Path

import av
import pyarrow.parquet as pq

from robo.dataset import layout
from robo.dataset import video as vid
from robo.dataset.features import camera_name, image_key, video_feature
from robo.dataset.importers import common as c
from robo.errors import RoboError

VERSIONS = ("v2.0", "v2.1")
INFO = "meta/info.json"


def read_jsonl(path: Path, keys: tuple[str, ...]) -> list[dict]:
    if not path.is_file():
        raise RoboError(f"{path}: missing")
    out = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except ValueError:
            raise RoboError(f"{path}: line {n} is not JSON") from None
        for key in keys:
            if not isinstance(row, dict) or key not in row:
                raise RoboError(f"{path}: line {n}: {key} missing")
        out.append(row)
    return out


def read_info(root: Path) -> dict:
    path = root / INFO
    if not path.is_file():
        raise RoboError(f"{path}: missing; not a LeRobot dataset folder")
    info = layout.read_json(path)
    version = str(info.get("codebase_version"))
    if version == layout.CODEBASE_VERSION:
        raise RoboError(f"{path}: codebase_version v3.0: already LeRobot v3.0, nothing to import; use it as it is "
                        f"(paths.raw_dataset={root})")
    if version not in VERSIONS:
        raise RoboError(f"{path}: codebase_version {version!r}, expected v2.1 (or v2.0)")
    for key in ("fps", "features", "data_path", "chunks_size"):
        if key not in info:
            raise RoboError(f"{path}: {key} missing")
    return info


TEMPLATE_FIELDS = {"data_path": {"episode_chunk", "episode_index"},
                   "video_path": {"episode_chunk", "episode_index", "video_key"}}


def _template(source: Path, info: dict, name: str, **fields) -> Path:
    """info.json's path template `name` filled in: only its own fields, plain (no attribute, index or
    conversion), and a result inside `source`; anything else is a one-line error naming the template."""
    import string

    where = f"{source / INFO}: {name} {info[name]!r}"
    try:
        parts = list(string.Formatter().parse(str(info[name])))
    except ValueError as exc:
        raise RoboError(f"{where}: not a path template ({exc})") from None
    for _, field, spec, conversion in parts:
        if field is None:
            continue
        if field not in TEMPLATE_FIELDS[name] or conversion or (spec and "{" in spec):
            raise RoboError(f"{where}: uses {{{field}{'!' + conversion if conversion else ''}}}; a {name} names "
                            f"only {', '.join(sorted(TEMPLATE_FIELDS[name]))}")
    try:
        rel = Path(str(info[name]).format(**fields))
    except (ValueError, TypeError) as exc:
        raise RoboError(f"{where}: cannot be filled in ({exc})") from None
    path = (source / rel).resolve()
    if rel.is_absolute() or ".." in rel.parts or not path.is_relative_to(source.resolve()):
        raise RoboError(f"{where}: points outside the dataset folder ({rel})")
    return source / rel


def _video_size(ft: dict, key: str, path: Path) -> tuple[int, int]:
    """(height, width) of a video feature: its info block, else its shape read by its names."""
    extra = ft.get("info") or {}
    if "video.height" in extra and "video.width" in extra:
        return int(extra["video.height"]), int(extra["video.width"])
    shape, names = list(ft.get("shape", [])), list(ft.get("names") or [])
    if len(shape) != 3:
        raise RoboError(f"{path}: features.{key}.shape {shape} is not [height, width, channels]")
    if names and names[0] in ("channel", "channels"):
        return int(shape[1]), int(shape[2])
    return int(shape[0]), int(shape[1])


def scan(source: Path, options) -> c.Plan:
    if not source.is_dir():
        raise RoboError(f"{source}: a LeRobot v2.1 dataset is a folder (meta/info.json, data/, videos/)")
    info = read_info(source)
    info_path = source / INFO
    fps = int(info["fps"])
    if options.fps is not None and int(options.fps) != fps:
        raise RoboError(f"{info_path}: fps is {fps}, import.fps={options.fps}; a v2.1 folder keeps its own "
                        "(leave import.fps=null)")
    layout.check_path_keys(info["features"], info_path)  # video keys fill video_path's {video_key}
    videos = [k for k, ft in info["features"].items() if ft.get("dtype") == "video"]
    cameras = c.pick_cameras([camera_name(k) for k in videos], options.cameras, str(info_path))
    renamed = {k: image_key(cameras[camera_name(k)]) for k in videos if camera_name(k) in cameras}
    features: dict = {}
    for key, ft in info["features"].items():
        if key in layout.DEFAULT_FEATURES:
            continue
        if ft.get("dtype") == "image":
            raise RoboError(f"{info_path}: features.{key} has dtype image (frames inside the parquet), which "
                            "robo import does not read; only video features")
        if ft.get("dtype") == "video":
            if key in renamed:
                features[renamed[key]] = video_feature(*_video_size(ft, key, info_path))
            continue
        if "dtype" not in ft or "shape" not in ft:
            raise RoboError(f"{info_path}: features.{key} needs dtype and shape")
        features[key] = {"dtype": ft["dtype"], "shape": list(ft["shape"]), "names": ft.get("names")}
    if renamed and not info.get("video_path"):
        raise RoboError(f"{info_path}: video_path missing (the dataset has video features)")
    tasks = {int(r["task_index"]): str(r["task"])
             for r in read_jsonl(source / "meta" / "tasks.jsonl", ("task_index", "task"))}
    rows = read_jsonl(source / "meta" / "episodes.jsonl", ("episode_index", "length"))
    if not rows:
        raise RoboError(f"{source / 'meta' / 'episodes.jsonl'}: no episodes")
    data_keys = [k for k in features if k not in renamed.values()]
    episodes = []
    for row in rows:
        ep, length = int(row["episode_index"]), int(row["length"])
        chunk = ep // int(info["chunks_size"])
        data = _template(source, info, "data_path", episode_chunk=chunk, episode_index=ep)
        if not data.is_file():
            raise RoboError(f"{data}: missing (episode {ep} of meta/episodes.jsonl)")
        try:
            meta = pq.read_metadata(data)
        except Exception as e:  # noqa: BLE001 - arrow raises many types for corrupt files
            raise RoboError(f"{data}: unreadable parquet ({e})") from None
        for key in [*data_keys, "task_index"]:
            if key not in meta.schema.to_arrow_schema().names:
                raise RoboError(f"{data}: column {key} missing")
        if meta.num_rows != length:
            raise RoboError(f"{data}: {meta.num_rows} rows, meta/episodes.jsonl says length {length}")
        mp4s = {}
        for key, new in renamed.items():
            mp4 = _template(source, info, "video_path", episode_chunk=chunk, video_key=key, episode_index=ep)
            if not mp4.is_file():
                raise RoboError(f"{mp4}: missing (episode {ep}, {key})")
            mp4s[new] = mp4
        episodes.append(c.Episode(f"episode {ep}", length, {"source_episode_index": ep},
                                  _reader(data, mp4s, data_keys, features, tasks, length)))
    return c.Plan("lerobot_v21", fps, features, options.robot_type or info.get("robot_type"), episodes)


def _frames_of(mp4: Path, length: int, size: list[int]):
    """The frames of one episode's video, checked for count and size against its rows."""
    n = 0
    try:
        for _, img in vid.iter_frames(mp4):
            if n == length:
                raise RoboError(f"{mp4}: more frames than the episode's {length} rows")
            if list(img.shape[:2]) != size:
                raise RoboError(f"{mp4}: frames are {img.shape[0]}x{img.shape[1]}, info.json says {size[0]}x{size[1]}")
            n += 1
            yield img
    except av.FFmpegError as e:
        raise RoboError(f"{mp4}: cannot decode the video ({e})") from None
    if n < length:
        raise RoboError(f"{mp4}: {n} frames, the episode has {length} rows")


def _reader(data: Path, mp4s: dict[str, Path], keys: list[str], features: dict, tasks: dict[int, str], length: int):
    def frames():
        table = pq.read_table(data, columns=[*keys, "task_index"])
        cols = {k: layout.column_numpy(table.column(k), features[k]) for k in keys}
        task_index = table.column("task_index").to_numpy()
        for t in set(task_index.tolist()) - set(tasks):
            raise RoboError(f"{data}: task_index {t} is not in meta/tasks.jsonl")
        streams = {k: _frames_of(p, length, features[k]["shape"][:2]) for k, p in mp4s.items()}
        for i in range(length):
            frame = {k: cols[k][i] for k in keys}
            for key, images in streams.items():
                frame[key] = next(images)
            yield frame, tasks[int(task_index[i])]
        for images in streams.values():  # the videos' own count check runs past their last frame
            next(images, None)
    return frames
