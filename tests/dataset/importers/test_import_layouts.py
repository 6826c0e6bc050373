"""Each published layout imports into a v3.0 dataset whose values, fps, tasks, frame counts and
pixels are the source's, and that `robo validate` passes."""

from __future__ import annotations

import json

import numpy as np
from import_helpers import LOW_DIM, options, write_aloha, write_robomimic, write_v21
from robo_testing import robo

from robo.dataset.importers import detect, import_dataset
from robo.dataset.importers.aloha_hdf5 import ALOHA_14
from robo.dataset.reader import LeRobotDataset
from robo.dataset.video import decode_all

STATE, ACTION = "observation.state", "action"


def episode(ds: LeRobotDataset, ep: int, key: str) -> np.ndarray:
    start, end = ds.episode_range(ep)
    return ds.columns[key][start:end]


def frames(ds: LeRobotDataset, ep: int, key: str) -> np.ndarray:
    """The decoded frames of episode `ep` of camera `key` (its slice of the concatenated MP4)."""
    e = ds.meta.episodes[ep]
    images, times = decode_all(ds.meta.video_file(ep, key))
    first = round(e[f"videos/{key}/from_timestamp"] * ds.meta.fps)
    assert np.allclose(times, np.arange(len(times)) / ds.meta.fps, atol=1e-4)
    return images[first:first + int(e["length"])]


def close_pixels(decoded: np.ndarray, source: np.ndarray) -> None:
    assert decoded.shape == source.shape
    err = np.abs(decoded.astype(np.int16) - source.astype(np.int16)).mean()
    assert err < 6, err


def validate_cli(project, dataset, episodes: int) -> None:
    """The real `robo validate` on `dataset` passes (no calibration: imported data has none)."""
    r = robo("validate", "validate.calibration=null", "tracking=off", f"paths.raw_dataset={dataset}", cwd=project)
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads((project / "reports" / "validate.json").read_text())
    assert report["ok"] and report["episodes"] == episodes and report["num_errors"] == 0, report


def test_aloha_folder(tmp_path):
    src = tmp_path / "sim_transfer_cube_scripted"
    wrote = write_aloha(src, lengths=(20, 15), cams=("top", "left_wrist"))
    assert detect(src) == "aloha_hdf5"
    summary = import_dataset(options(src), dataset=tmp_path / "raw")
    assert summary == {**summary, "layout": "aloha_hdf5", "episodes": 2, "frames": 35, "fps": 50, "cameras": 2}
    ds = LeRobotDataset(tmp_path / "raw")
    assert ds.meta.fps == 50 and ds.meta.total_episodes == 2 and len(ds) == 35
    assert ds.meta.info["robot_type"] == "aloha"
    assert ds.meta.features[STATE]["names"] == ALOHA_14 and ds.meta.features[ACTION]["shape"] == [14]
    assert ds.meta.tasks == ["sim_transfer_cube_scripted"]
    for ep, arrays in enumerate(wrote):
        assert np.array_equal(episode(ds, ep, STATE), arrays["qpos"])
        assert np.array_equal(episode(ds, ep, ACTION), arrays["action"])
        assert ds.episode_metadata(ep) == {"source": f"episode_{ep}.hdf5", "sim": True}
        for cam in ("top", "left_wrist"):
            close_pixels(frames(ds, ep, f"observation.images.{cam}"), arrays["images"][cam])
    assert ds.meta.features["observation.images.top"]["shape"] == [48, 64, 3]


def test_aloha_options(tmp_path):
    """A single file, qpos+qvel as the state, a renamed camera, the task and fps given."""
    wrote = write_aloha(tmp_path / "aloha", lengths=(8,), cams=("top", "angle"))
    opts = options(tmp_path / "aloha" / "episode_0.hdf5", state_keys=["qpos", "qvel"], cameras={"top": "cam_high"},
                   task="transfer the cube", fps=25)
    import_dataset(opts, dataset=tmp_path / "raw")
    ds = LeRobotDataset(tmp_path / "raw")
    assert ds.meta.fps == 25 and ds.meta.tasks == ["transfer the cube"]
    assert ds.meta.video_keys == ["observation.images.cam_high"]
    assert ds.meta.features[STATE]["names"][14] == "qvel_0"
    assert np.array_equal(episode(ds, 0, STATE), np.concatenate([wrote[0]["qpos"], wrote[0]["qvel"]], 1))
    close_pixels(frames(ds, 0, "observation.images.cam_high"), wrote[0]["images"]["top"])


def test_robomimic_file(project, tmp_path):
    src = tmp_path / "lift" / "image.hdf5"
    wrote = write_robomimic(src, lengths=(12, 15, 10), langs=[None, "lift the red cube", None])
    assert detect(src) == "robomimic_hdf5"
    import_dataset(options(src), dataset=tmp_path / "raw")
    ds = LeRobotDataset(tmp_path / "raw")
    assert ds.meta.fps == 20 and ds.meta.total_episodes == 3 and len(ds) == 37
    assert ds.meta.info["robot_type"] == "Panda"
    order = sorted(LOW_DIM)  # the documented state order: low-dim keys alphabetically
    names = ds.meta.features[STATE]["names"]
    assert len(names) == sum(LOW_DIM.values()) and names[:2] == ["object_0", "object_1"]
    assert ds.meta.tasks == ["Lift", "lift the red cube"]
    for ep, arrays in enumerate(wrote):
        state = np.concatenate([arrays["obs"][k] for k in order], axis=1)
        assert np.array_equal(episode(ds, ep, STATE), state.astype(np.float32))  # robomimic stores float64
        assert np.array_equal(episode(ds, ep, ACTION), arrays["actions"].astype(np.float32))
        assert ds[ds.episode_range(ep)[0]]["task"] == ("lift the red cube" if ep == 1 else "Lift")
        close_pixels(frames(ds, ep, "observation.images.agentview"), arrays["agentview_image"])
    assert ds.episode_metadata(2) == {"source": "demo_2"}
    validate_cli(project, tmp_path / "raw", episodes=3)


def test_robomimic_state_keys_and_control_freq(tmp_path):
    src = tmp_path / "can.hdf5"
    env_args = {"env_name": "PickPlaceCan", "env_kwargs": {"control_freq": 10, "robots": "Sawyer"}}
    wrote = write_robomimic(src, lengths=(6, 7), env_args=env_args)
    import_dataset(options(src, state_keys=["robot0_eef_pos", "robot0_gripper_qpos"], cameras={}), tmp_path / "raw")
    ds = LeRobotDataset(tmp_path / "raw")
    assert ds.meta.fps == 10 and ds.meta.video_keys == [] and ds.meta.info["robot_type"] == "Sawyer"
    expect = np.concatenate([wrote[1]["obs"]["robot0_eef_pos"], wrote[1]["obs"]["robot0_gripper_qpos"]], 1)
    assert np.array_equal(episode(ds, 1, STATE), expect.astype(np.float32))


def test_lerobot_v21_folder(project, tmp_path):
    src = tmp_path / "v21"
    wrote = write_v21(src, lengths=(10, 12, 9), cams=("top", "wrist"), fps=30)
    assert detect(src) == "lerobot_v21"
    import_dataset(options(src), dataset=tmp_path / "raw")
    ds = LeRobotDataset(tmp_path / "raw")
    assert ds.meta.info["codebase_version"] == "v3.0" and ds.meta.info["robot_type"] == "so100"
    assert ds.meta.fps == 30 and ds.meta.total_episodes == 3 and len(ds) == 31
    assert ds.meta.tasks == ["pick", "place"]
    assert ds.meta.features["next.done"]["dtype"] == "bool"
    assert ds.meta.features[STATE]["names"] == [f"motor_{i}" for i in range(6)]
    # v3.0: episodes share one data file and one video file per camera
    assert sorted(p.name for p in (tmp_path / "raw" / "data").rglob("*.parquet")) == ["file-000.parquet"]
    for ep, arrays in enumerate(wrote):
        for key in (STATE, ACTION, "next.reward", "next.done"):
            assert np.array_equal(episode(ds, ep, key), arrays[key]), key
        assert ds.meta.episodes[ep]["tasks"] == [arrays["task"]]
        assert ds.episode_metadata(ep) == {"source_episode_index": ep}
        for cam in ("top", "wrist"):
            close_pixels(frames(ds, ep, f"observation.images.{cam}"), arrays["images"][cam])
    validate_cli(project, tmp_path / "raw", episodes=3)


def test_cli_import_then_validate(project, tmp_path):
    """`robo import` (layout detected) through the real CLI, then `robo validate`."""
    write_aloha(tmp_path / "aloha", lengths=(12, 9))
    out = project / "data" / "imported"
    r = robo("import", f"import.source={tmp_path / 'aloha'}", "tracking=off", f"paths.raw_dataset={out}", cwd=project)
    assert r.returncode == 0, r.stderr
    assert "aloha_hdf5" in r.stdout and LeRobotDataset(out).meta.total_episodes == 2
    assert sorted(p.name for p in out.parent.iterdir()) == [".imported.lock", "imported"]  # no temporary left
    validate_cli(project, out, episodes=2)
