"""Small files in the published layouts robo imports, written the way their own tools write them:
ACT/ALOHA episode_N.hdf5 (h5py), a robomimic demo file (h5py) and a LeRobot v2.1 folder (pyarrow
parquet, PyAV MP4s, the v2.1 meta files). Each returns the arrays it wrote, to compare after import."""

from __future__ import annotations

import dataclasses
import functools
import json
from fractions import Fraction
from pathlib import Path

import av
import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


@functools.cache
def _defaults():
    from robo_testing import ROOT, preset

    return preset("import", root=ROOT)  # composed once: conf/import/default.yaml's values


def options(source, **values):
    """The typed `import` node of conf/ with `source` and some values changed."""
    return dataclasses.replace(_defaults(), source=str(source), **values)


def image(ep: int, i: int, cam: int, h: int, w: int) -> np.ndarray:
    """A smooth frame that changes every step (a codec keeps it close, so pixels can be compared)."""
    yy, xx = np.mgrid[0:h, 0:w]
    r = (xx * 3 + i * 4 + ep * 30) % 256
    g = (yy * 3 + cam * 70) % 256
    b = np.full_like(xx, (i * 6 + ep * 9 + cam * 40) % 256)
    return np.stack([r, g, b], -1).astype(np.uint8)


def frames_of(ep: int, n: int, cam: int, h: int, w: int) -> np.ndarray:
    return np.stack([image(ep, i, cam, h, w) for i in range(n)])


# ----------------------------------------------------------------------------- ACT / ALOHA
def write_aloha(folder: Path, lengths=(20, 15), cams=("top",), size=(48, 64), seed=0) -> list[dict]:
    """episode_<i>.hdf5 as ACT's record_sim_episodes.py writes them (float32 qpos/qvel/action, sim attr)."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    out = []
    for ep, t in enumerate(lengths):
        arrays = {"qpos": rng.normal(size=(t, 14)).astype(np.float32),
                  "qvel": rng.normal(size=(t, 14)).astype(np.float32),
                  "action": rng.normal(size=(t, 14)).astype(np.float32),
                  "images": {cam: frames_of(ep, t, c, *size) for c, cam in enumerate(cams)}}
        with h5py.File(folder / f"episode_{ep}.hdf5", "w", rdcc_nbytes=1024 ** 2 * 2) as root:
            root.attrs["sim"] = True
            obs = root.create_group("observations")
            images = obs.create_group("images")
            for cam in cams:
                images.create_dataset(cam, (t, *size, 3), dtype="uint8", chunks=(1, *size, 3))
            obs.create_dataset("qpos", (t, 14), dtype="float32")
            obs.create_dataset("qvel", (t, 14), dtype="float32")
            root.create_dataset("action", (t, 14), dtype="float32")
            root["/observations/qpos"][...] = arrays["qpos"]
            root["/observations/qvel"][...] = arrays["qvel"]
            root["/action"][...] = arrays["action"]
            for cam in cams:
                root[f"/observations/images/{cam}"][...] = arrays["images"][cam]
        out.append(arrays)
    return out


# ----------------------------------------------------------------------------- robomimic
LOW_DIM = {"object": 10, "robot0_eef_pos": 3, "robot0_eef_quat": 4, "robot0_gripper_qpos": 2}
ENV_ARGS = {"env_name": "Lift", "type": 1, "env_kwargs": {"control_freq": 20, "robots": ["Panda"]}}


def write_robomimic(path: Path, lengths=(12, 15, 10), size=(32, 32), env_args=ENV_ARGS, langs=None,
                    seed=0) -> list[dict]:
    """data/demo_<i> groups as robomimic's dataset docs describe them (float64 low-dim obs and actions)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    out = []
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["total"] = int(sum(lengths))
        data.attrs["env_args"] = json.dumps(env_args)
        for ep, t in enumerate(lengths):
            arrays = {"actions": rng.uniform(-1, 1, (t, 7)),
                      "obs": {k: rng.normal(size=(t, d)) for k, d in LOW_DIM.items()},
                      "agentview_image": frames_of(ep, t, 0, *size)}
            demo = data.create_group(f"demo_{ep}")
            demo.attrs["num_samples"] = t
            if langs and langs[ep]:
                demo.attrs["ep_meta"] = json.dumps({"lang": langs[ep]})
            demo.create_dataset("actions", data=arrays["actions"])
            demo.create_dataset("rewards", data=np.zeros(t))
            demo.create_dataset("dones", data=np.zeros(t, np.int64))
            demo.create_dataset("states", data=rng.normal(size=(t, 32)))
            for group in ("obs", "next_obs"):
                g = demo.create_group(group)
                for k, v in arrays["obs"].items():
                    g.create_dataset(k, data=v)
                g.create_dataset("agentview_image", data=arrays["agentview_image"], compression="gzip")
            out.append(arrays)
    return out


# ----------------------------------------------------------------------------- LeRobot v2.1
def write_mp4(path: Path, frames: np.ndarray, fps: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w") as c:
        s = c.add_stream("libx264", rate=fps, options={"g": "2", "crf": "18", "bf": "0"})
        s.width, s.height, s.pix_fmt = frames.shape[2], frames.shape[1], "yuv420p"
        s.time_base = Fraction(1, fps)
        for i, img in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(img, format="rgb24")
            frame.pts = i
            for p in s.encode(frame):
                c.mux(p)
        for p in s.encode():
            c.mux(p)


def write_v21(root: Path, lengths=(10, 12), cams=("top",), size=(48, 64), fps=30, tasks=("pick", "place"),
              seed=0) -> list[dict]:
    """A LeRobot v2.1 folder: info.json, episodes.jsonl, tasks.jsonl, episodes_stats.jsonl, one parquet and one
    mp4 per camera per episode; episode e has task tasks[e % len(tasks)]."""
    rng = np.random.default_rng(seed)
    h, w = size
    features = {
        "observation.state": {"dtype": "float32", "shape": [6], "names": [f"motor_{i}" for i in range(6)]},
        "action": {"dtype": "float32", "shape": [6], "names": [f"motor_{i}" for i in range(6)]},
        "next.reward": {"dtype": "float32", "shape": [1], "names": None},
        "next.done": {"dtype": "bool", "shape": [1], "names": None},
        **{f"observation.images.{cam}": {
            "dtype": "video", "shape": [h, w, 3], "names": ["height", "width", "channels"],
            "info": {"video.fps": float(fps), "video.height": h, "video.width": w, "video.channels": 3,
                     "video.codec": "h264", "video.pix_fmt": "yuv420p", "video.is_depth_map": False,
                     "has_audio": False}} for cam in cams},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }
    info = {"codebase_version": "v2.1", "robot_type": "so100", "total_episodes": len(lengths),
            "total_frames": int(sum(lengths)), "total_tasks": len(tasks), "total_videos": len(lengths) * len(cams),
            "total_chunks": 1, "chunks_size": 1000, "fps": fps, "splits": {"train": f"0:{len(lengths)}"},
            "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
            "video_path": "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4",
            "features": features}
    (root / "meta").mkdir(parents=True, exist_ok=True)
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    (root / "meta" / "tasks.jsonl").write_text(
        "".join(json.dumps({"task_index": i, "task": t}) + "\n" for i, t in enumerate(tasks)))
    out, start, episodes = [], 0, []
    for ep, t in enumerate(lengths):
        arrays = {"observation.state": rng.normal(size=(t, 6)).astype(np.float32),
                  "action": rng.normal(size=(t, 6)).astype(np.float32),
                  "next.reward": rng.normal(size=t).astype(np.float32),
                  "next.done": np.arange(t) == t - 1,
                  "task": tasks[ep % len(tasks)],
                  "images": {cam: frames_of(ep, t, c, h, w) for c, cam in enumerate(cams)}}
        vec = pa.list_(pa.float32())  # what HF datasets writes for a Sequence feature
        table = pa.table({
            "observation.state": pa.array(arrays["observation.state"].tolist(), vec),
            "action": pa.array(arrays["action"].tolist(), vec),
            "next.reward": pa.array(arrays["next.reward"]),
            "next.done": pa.array(arrays["next.done"]),
            "timestamp": pa.array(np.arange(t, dtype=np.float32) / fps),
            "frame_index": pa.array(np.arange(t, dtype=np.int64)),
            "episode_index": pa.array(np.full(t, ep, np.int64)),
            "index": pa.array(np.arange(start, start + t, dtype=np.int64)),
            "task_index": pa.array(np.full(t, ep % len(tasks), np.int64)),
        })
        data = root / info["data_path"].format(episode_chunk=0, episode_index=ep)
        data.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, data)
        for cam in cams:
            key = f"observation.images.{cam}"
            write_mp4(root / info["video_path"].format(episode_chunk=0, video_key=key, episode_index=ep),
                      arrays["images"][cam], fps)
        episodes.append({"episode_index": ep, "tasks": [arrays["task"]], "length": t})
        start += t
        out.append(arrays)
    (root / "meta" / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    (root / "meta" / "episodes_stats.jsonl").write_text("".join(
        json.dumps({"episode_index": e["episode_index"], "stats": {}}) + "\n" for e in episodes))
    return out
