"""robomimic HDF5: one file, one group per demonstration, as robomimic's dataset docs describe it.

    data                     attrs env_args (JSON: env_name, env_kwargs.control_freq, robots), total
    data/demo_N/actions      (T, A) float          -> action
    data/demo_N/obs/<key>    (T, D) float          -> observation.state: the low-dim keys concatenated
                                                      (import.state_keys, default all in alphabetical order)
    data/demo_N/obs/<cam>_image (T, H, W, 3) uint8 -> observation.images.<cam> (video)
    data/demo_N              attrs num_samples (= T), ep_meta (JSON; its `lang` is the episode's task)

Demos go in natural order (demo_2 before demo_10). Rewards, dones, states, next_obs, masks and
depth images are not imported. robosuite steps at control_freq (20 Hz unless env_args say otherwise).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from robo.dataset.features import ACTION, STATE, image_key, video_feature
from robo.dataset.importers import common as c
from robo.errors import RoboError

DEFAULT_FPS = 20
IMAGE_SUFFIX = "_image"


def _json_attr(attrs, key: str, path: Path, where: str) -> dict:
    raw = attrs.get(key)
    if raw is None:
        return {}
    try:
        value = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
    except ValueError:
        raise RoboError(f"{path}: {where} attrs {key} is not JSON") from None
    return value if isinstance(value, dict) else {}


def _obs_kinds(obs) -> tuple[list[str], list[str]]:
    """(low-dim keys, camera names) of one demo's obs group."""
    low, cams = [], []
    for key in sorted(obs):
        ds = obs[key]
        if key.endswith(IMAGE_SUFFIX) and ds.ndim == 4 and ds.shape[-1] == 3:
            cams.append(key[: -len(IMAGE_SUFFIX)])
        elif ds.ndim <= 2 and ds.dtype.kind in "fiub":
            low.append(key)
    return low, cams


def scan(source: Path, options) -> c.Plan:
    if not source.is_file():
        raise RoboError(f"{source}: a robomimic dataset is one .hdf5 file, not a folder")
    with c.open_h5(source) as f:
        data = f.get("data")
        if data is None:
            raise RoboError(f"{source}: data missing (robomimic keeps its demos under data/demo_N)")
        demos = sorted((k for k in data if k.startswith("demo")), key=c.natural_key)
        if not demos:
            raise RoboError(f"{source}: data has no demo_N groups")
        env_args = _json_attr(data.attrs, "env_args", source, "data")
        kwargs = env_args.get("env_kwargs") or {}
        first_obs = data[demos[0]].get("obs")
        if first_obs is None:
            raise RoboError(f"{source}: data/{demos[0]}/obs missing")
        low, found_cams = _obs_kinds(first_obs)
        state_keys = list(options.state_keys or low)
        if not state_keys:
            raise RoboError(f"{source}: data/{demos[0]}/obs has no low-dim keys for observation.state")
        cameras = c.pick_cameras(found_cams, options.cameras, f"{source}: data/{demos[0]}/obs")
        widths: dict[str, int] = {}
        sizes: dict[str, tuple[int, int]] = {}
        episodes = []
        default_task = options.task or env_args.get("env_name") or source.stem
        for demo in demos:
            where = f"data/{demo}"
            actions = c.dataset(f, f"{where}/actions", source)
            rows = {"actions": c.rows_of(actions, f"{where}/actions", source, (2,))}
            dims = {ACTION: int(actions.shape[1])}
            for key in state_keys:
                ds = c.dataset(f, f"{where}/obs/{key}", source)
                rows[f"obs/{key}"] = c.rows_of(ds, f"{where}/obs/{key}", source, (1, 2))
                dims[key] = int(np.prod(ds.shape[1:], dtype=int))
            for cam in cameras:
                key = f"{where}/obs/{cam}{IMAGE_SUFFIX}"
                ds = c.dataset(f, key, source)
                size = c.image_shape(ds, key, source)
                if sizes.setdefault(cam, size) != size:
                    raise RoboError(f"{source}: {key} is {size[0]}x{size[1]}, data/{demos[0]} has "
                                    f"{sizes[cam][0]}x{sizes[cam][1]}")
                rows[f"obs/{cam}{IMAGE_SUFFIX}"] = int(ds.shape[0])
            length = c.same_rows(source, f"{where}: ", rows)
            declared = data[demo].attrs.get("num_samples")
            if declared is not None and int(declared) != length:
                raise RoboError(f"{source}: {where}: attrs num_samples is {int(declared)}, actions has {length} rows")
            if length == 0:
                raise RoboError(f"{source}: {where}/actions has no rows")
            for key, width in dims.items():
                if widths.setdefault(key, width) != width:
                    name = "actions" if key == ACTION else f"obs/{key}"
                    raise RoboError(f"{source}: {where}/{name} has {width} columns, data/{demos[0]} has {widths[key]}")
            lang = _json_attr(data[demo].attrs, "ep_meta", source, where).get("lang")
            task = str(lang) if lang else default_task
            episodes.append(c.Episode(demo, length, {"source": demo},
                                      _reader(source, where, length, state_keys, cameras, task)))
    fps = int(options.fps or kwargs.get("control_freq") or DEFAULT_FPS)
    robots = kwargs.get("robots")
    robot = robots[0] if isinstance(robots, list) and robots else robots
    features = {STATE: c.vector_feature([n for k in state_keys for n in c.column_names(k, widths[k])]),
                ACTION: c.vector_feature(c.column_names(ACTION, widths[ACTION]))}
    for cam, name in cameras.items():
        features[image_key(name)] = video_feature(*sizes[cam])
    return c.Plan("robomimic_hdf5", fps, features, options.robot_type or (str(robot) if robot else "robomimic"),
                  episodes)


def _reader(path: Path, where: str, length: int, state_keys: list[str], cameras: dict[str, str], task: str):
    def frames():
        with c.open_h5(path) as f:
            group = f[where]
            state = np.concatenate([c.as_matrix(group["obs"][k][:]) for k in state_keys], axis=1)
            action = c.as_matrix(group["actions"][:])
            streams = {image_key(name): c.image_blocks(group["obs"][f"{cam}{IMAGE_SUFFIX}"], length)
                       for cam, name in cameras.items()}
            for i in range(length):
                frame = {STATE: state[i], ACTION: action[i]}
                frame.update({key: next(images) for key, images in streams.items()})
                yield frame, task
    return frames
