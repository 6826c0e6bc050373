"""Writer -> reader round trip, layout, roll-over, resume, v2.x rejection."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from robo.dataset import layout
from robo.dataset.reader import LeRobotDataset
from robo.dataset.synthetic import features, image
from robo.dataset.validate import validate_dataset
from robo.dataset.video import decode_all
from robo.dataset.writer import DatasetWriter
from robo.errors import RoboError


def write(root, episodes=(12, 9), codec="libsvtav1", **kw):
    rng = np.random.default_rng(1)
    frames = []
    with DatasetWriter.create(root, fps=30, features=features(("top", "wrist"), 32, 4), robot_type="t",
                              video_codec=codec, **kw) as w:
        for ep, n in enumerate(episodes):
            for i in range(n):
                f = {"observation.state": rng.normal(size=4).astype(np.float32),
                     "action": rng.normal(size=4).astype(np.float32),
                     "observation.images.top": image(ep, i, 0, 32),
                     "observation.images.wrist": image(ep, i, 1, 32)}
                w.add_frame(f, task=f"task {ep % 2}")
                frames.append(f)
            assert w.save_episode({"side": "left", "ep": ep}) == ep
        assert w.queue_state()["maxsize"] > 0
    return frames


@pytest.mark.parametrize("codec", ["libsvtav1", "h264"])
def test_round_trip(tmp_path, codec):
    root = tmp_path / "ds"
    frames = write(root, codec=codec)
    ds = LeRobotDataset(root)
    assert len(ds) == len(frames) == 21
    assert ds.meta.tasks == ["task 0", "task 1"]
    assert ds.episode_metadata(1) == {"side": "left", "ep": 1}
    for i, f in enumerate(frames):
        np.testing.assert_array_equal(ds.columns["observation.state"][i], f["observation.state"])
        np.testing.assert_array_equal(ds.columns["action"][i], f["action"])
    item = ds[15]  # episode 1, frame 3
    assert (item["episode_index"], item["frame_index"], item["index"], item["task"]) == (1, 3, 15, "task 1")
    assert item["timestamp"] == pytest.approx(3 / 30)
    for key in ("observation.images.top", "observation.images.wrist"):
        err = np.abs(item[key].astype(int) - frames[15][key].astype(int)).mean()
        assert err < 6, err  # codec loss only
    # Every episode's frames decode in order, count equal to rows.
    for ep in range(2):
        got = list(ds.iter_episode(ep))
        lo, hi = ds.episode_range(ep)
        assert len(got) == hi - lo
        diff = [np.abs(g["observation.images.top"].astype(int) - frames[lo + k]["observation.images.top"]).mean()
                for k, g in enumerate(got)]
        assert max(diff) < 6
    vid = root / layout.video_path("observation.images.top", 0, 0)
    decoded, times = decode_all(vid)
    assert len(decoded) == len(frames)  # both episodes concatenated in one file
    np.testing.assert_allclose(times, np.arange(len(frames)) / 30, atol=1e-4)
    info = json.loads((root / layout.INFO).read_text())
    assert info["codebase_version"] == "v3.0" and info["total_frames"] == 21 and info["splits"] == {"train": "0:2"}
    codec_name = info["features"]["observation.images.top"]["info"]["video.codec"]
    assert codec_name == ("av1" if codec == "libsvtav1" else "h264")
    ep_rows = pq.read_table(root / layout.EPISODES_FILE).to_pylist()
    assert ep_rows[1]["videos/observation.images.top/from_timestamp"] == pytest.approx(12 / 30)
    assert ep_rows[1]["videos/observation.images.top/to_timestamp"] == pytest.approx(21 / 30)
    assert np.asarray(ep_rows[0]["stats/action/mean"]).shape == (4,)
    assert np.asarray(ep_rows[0]["stats/observation.images.top/mean"]).shape == (3, 1, 1)
    stats = ds.meta.stats
    acts = np.stack([f["action"] for f in frames])
    np.testing.assert_allclose(stats["action"]["mean"], acts.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats["action"]["std"], acts.std(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats["action"]["min"], acts.min(0))
    assert stats["action"]["count"].tolist() == [21]
    assert validate_dataset(root)["ok"]


def test_roll_over_and_resume(tmp_path):
    root = tmp_path / "ds"
    # Tiny file limits: every episode starts new data and video files.
    write(root, episodes=(5, 6, 7), data_files_size_in_mb=1e-6, video_files_size_in_mb=1e-6)
    assert len(list((root / "data").glob("*/*.parquet"))) == 3
    assert len(list((root / "videos" / "observation.images.top").glob("*/*.mp4"))) == 3
    w = DatasetWriter.open(root)
    assert w.num_episodes == 3
    rng = np.random.default_rng(0)
    for i in range(4):
        w.add_frame({"observation.state": rng.normal(size=4).astype(np.float32),
                     "action": np.zeros(4, np.float32),
                     "observation.images.top": image(3, i, 0, 32),
                     "observation.images.wrist": image(3, i, 1, 32)}, task="new task")
    assert w.save_episode() == 3
    w.close()
    ds = LeRobotDataset(root)
    assert len(ds) == 22 and ds.meta.tasks[-1] == "new task"
    assert ds[21]["frame_index"] == 3 and ds[21]["task"] == "new task"
    report = validate_dataset(root)
    assert report["ok"], report["errors"]


def test_discard_and_errors(tmp_path):
    root = tmp_path / "ds"
    w = DatasetWriter.create(root, fps=10, features=features((), 32, 2))
    w.add_frame({"observation.state": np.zeros(2, np.float32), "action": np.zeros(2, np.float32)}, task="t")
    w.discard_episode()
    with pytest.raises(RoboError, match="no frames"):
        w.save_episode()
    with pytest.raises(RoboError, match="missing features"):
        w.add_frame({"action": np.zeros(2, np.float32)}, task="t")
    with pytest.raises(RoboError, match="shape"):
        w.add_frame({"observation.state": np.zeros(3, np.float32), "action": np.zeros(2, np.float32)}, task="t")
    w.add_frame({"observation.state": np.ones(2, np.float32), "action": np.ones(2, np.float32)}, task="t")
    assert w.save_episode() == 0
    w.close()
    with pytest.raises(RoboError, match="not empty"):
        DatasetWriter.create(root, fps=10, features=features((), 32, 2))
    info = json.loads((root / layout.INFO).read_text())
    assert info["video_path"] is None
    assert len(LeRobotDataset(root)) == 1 and validate_dataset(root)["ok"]


def test_v2_dataset_needs_conversion(tmp_path):
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "info.json").write_text(json.dumps({"codebase_version": "v2.1", "fps": 30}))
    with pytest.raises(RoboError, match="v2.1.*convert"):
        LeRobotDataset(tmp_path)


def test_append_to_a_dataset_whose_episode_metadata_spans_two_files(tmp_path):
    """LeRobot spreads meta/episodes over several files; appending must not copy rows into file-000."""
    from robo.dataset import meta as mt
    from robo.dataset.synthetic import frame, make_dataset

    root = make_dataset(tmp_path / "ds", episodes=3, frames=10, cameras=("top",), codec="h264")
    table = pq.read_table(root / layout.EPISODES_FILE)
    first, second = table.slice(0, 2), table.slice(2)
    col = second.schema.get_field_index("meta/episodes/file_index")
    second = second.set_column(col, "meta/episodes/file_index", pa.array([1] * second.num_rows, pa.int64()))
    pq.write_table(first, root / layout.EPISODES_FILE)
    pq.write_table(second, root / layout.episodes_path(0, 1))
    rng = np.random.default_rng(1)
    with DatasetWriter.open(root) as w:
        for ep in range(2):
            for i in range(10):
                w.add_frame(frame(3 + ep, i, rng, ("top",), 32, 6), task="reach the goal")
            w.save_episode({"seed": 10 + ep})
    rows = mt.read_episodes(root)
    assert [r["episode_index"] for r in rows] == [0, 1, 2, 3, 4]  # no row twice
    assert pq.read_metadata(root / layout.EPISODES_FILE).num_rows == 2  # file-000 untouched
    assert pq.read_metadata(root / layout.episodes_path(0, 1)).num_rows == 3  # the appends went to the last file
    assert validate_dataset(root)["ok"]
    assert len(LeRobotDataset(root)) == 50


def test_recording_files_stay_small_and_the_totals_stay_exact(tmp_path):
    """max_file_mb bounds every data and video file while recording (each save copies at most that
    much); the dataset-wide stats, combined episode by episode, equal the aggregate of all rows."""
    from robo.dataset import meta as mt
    from robo.dataset.synthetic import frame

    root = tmp_path / "ds"
    rng = np.random.default_rng(0)
    with DatasetWriter.create(root, fps=30, features=features(("top",), 32, 4), video_codec="h264",
                              max_file_mb=0.004) as w:
        for ep in range(8):
            for i in range(25):
                w.add_frame(frame(ep, i, rng, ("top",), 32, 4), task="reach")
            w.save_episode({"ep": ep})
    videos = sorted(root.glob("videos/*/*/*.mp4"))
    data = sorted(root.glob("data/*/*.parquet"))
    assert len(videos) > 1 and len(data) > 1
    assert max(p.stat().st_size for p in videos + data) < 0.004 * 2**20 + 16 * 1024  # the limit plus one episode
    assert validate_dataset(root)["ok"]
    assert len(LeRobotDataset(root)) == 200
    written = json.loads((root / layout.STATS).read_text())
    full = mt.aggregate_stats(mt.read_episodes(root))
    for key, per in full.items():
        for stat, value in per.items():
            np.testing.assert_allclose(np.asarray(written[key][stat]), value, rtol=1e-9, atol=1e-12,
                                       err_msg=f"{key}/{stat}")
    with DatasetWriter.open(root, max_file_mb=0.004) as w:  # resume keeps combining from the totals
        for i in range(25):
            w.add_frame(frame(8, i, rng, ("top",), 32, 4), task="reach")
        w.save_episode({"ep": 8})
    assert validate_dataset(root)["ok"]
