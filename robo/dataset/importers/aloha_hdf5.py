"""ACT/ALOHA HDF5: one file per episode (`episode_0.hdf5`, ...), as ACT's record_sim_episodes.py and
ALOHA's record_episodes.py write them.

    /observations/qpos           (T, 14) float   -> observation.state (import.state_keys: default [qpos])
    /observations/qvel, effort   (T, 14) float   -> only when named in import.state_keys
    /observations/images/<cam>   (T, H, W, 3) uint8 -> observation.images.<cam> (video)
    /action                      (T, 14) float   -> action
    attrs sim                    bool            -> the episode's metadata

No fps is stored: ALOHA records at 50 Hz (DT = 0.02 s). JPEG-compressed files (attr compress=True)
are refused: their frames would need decoding first.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robo.dataset.features import ACTION, STATE, image_key, video_feature
from robo.dataset.importers import common as c
from robo.errors import RoboError

DEFAULT_FPS = 50
DEFAULT_STATE_KEYS = ("qpos",)
ROBOT_TYPE = "aloha"
# ALOHA's bimanual joint order (6 arm joints + gripper, left arm then right), for 14-column arrays.
JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate", "gripper")
ALOHA_14 = [f"{side}_{joint}" for side in ("left", "right") for joint in JOINTS]
IMAGES = "/observations/images"


def episode_files(source: Path) -> list[Path]:
    if source.is_file():
        return [source]
    found = c.hdf5_files(source)
    if not found:
        raise RoboError(f"{source}: no .hdf5 files (an ALOHA dataset is a folder of episode_*.hdf5)")
    return found


def _shapes(f, path: Path, state_keys: list[str]) -> dict:
    """Row counts, vector widths and cameras of one file; one line naming the key on bad input."""
    if f.attrs.get("compress", False):
        raise RoboError(f"{path}: attrs compress=True (JPEG-compressed images) is not supported; store the "
                        f"frames uncompressed (T, H, W, 3)")
    action = c.dataset(f, "/action", path)
    rows = {"/action": c.rows_of(action, "/action", path, (2,))}
    widths = {ACTION: int(action.shape[1])}
    for key in state_keys:
        name = f"/observations/{key}"
        ds = c.dataset(f, name, path)
        rows[name] = c.rows_of(ds, name, path, (1, 2))
        widths[key] = int(np.prod(ds.shape[1:], dtype=int))
    cams = {}
    group = f.get(IMAGES)
    for cam in sorted(group) if group is not None else []:
        name = f"{IMAGES}/{cam}"
        ds = c.dataset(f, name, path)
        cams[cam] = c.image_shape(ds, name, path)
        rows[name] = int(ds.shape[0])
    length = c.same_rows(path, "", rows)
    if length == 0:
        raise RoboError(f"{path}: /action has no rows")
    return {"length": length, "widths": widths, "cameras": cams, "sim": f.attrs.get("sim")}


def scan(source: Path, options) -> c.Plan:
    state_keys = list(options.state_keys or DEFAULT_STATE_KEYS)
    files = episode_files(source)
    first = None
    episodes = []
    task = options.task or (source if source.is_dir() else source.parent).resolve().name
    for path in files:
        with c.open_h5(path) as f:
            shape = _shapes(f, path, state_keys)
        if first is None:
            first, first_path = shape, path
            cameras = c.pick_cameras(list(shape["cameras"]), options.cameras, str(path))
        for key, width in shape["widths"].items():
            if width != first["widths"][key]:
                where = "/action" if key == ACTION else f"/observations/{key}"
                raise RoboError(f"{path}: {where} has {width} columns, {first_path.name} has {first['widths'][key]}")
        for cam in cameras:
            if shape["cameras"].get(cam) != first["cameras"][cam]:
                got = shape["cameras"].get(cam, "missing")
                raise RoboError(f"{path}: {IMAGES}/{cam} is {got}, {first_path.name} has {first['cameras'][cam]}")
        meta = {"source": path.name}
        if shape["sim"] is not None:
            meta["sim"] = bool(shape["sim"])
        episodes.append(c.Episode(path.name, shape["length"], meta,
                                  _reader(path, shape["length"], state_keys, cameras, task)))
    widths = first["widths"]
    state_names = (ALOHA_14 if state_keys == ["qpos"] and widths["qpos"] == 14 else
                   [n for k in state_keys for n in c.column_names(k, widths[k])])
    features = {STATE: c.vector_feature(state_names),
                ACTION: c.vector_feature(ALOHA_14 if widths[ACTION] == 14 else c.column_names(ACTION, widths[ACTION]))}
    for cam, name in cameras.items():
        features[image_key(name)] = video_feature(*first["cameras"][cam])
    return c.Plan("aloha_hdf5", int(options.fps or DEFAULT_FPS), features, options.robot_type or ROBOT_TYPE, episodes)


def _reader(path: Path, length: int, state_keys: list[str], cameras: dict[str, str], task: str):
    def frames():
        with c.open_h5(path) as f:
            state = np.concatenate([c.as_matrix(f[f"/observations/{k}"][:]) for k in state_keys], axis=1)
            action = c.as_matrix(f["/action"][:])
            streams = {image_key(name): c.image_blocks(f[f"{IMAGES}/{cam}"], length) for cam, name in cameras.items()}
            for i in range(length):
                frame = {STATE: state[i], ACTION: action[i]}
                frame.update({key: next(images) for key, images in streams.items()})
                yield frame, task
    return frames
