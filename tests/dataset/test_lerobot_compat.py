"""A dataset written by LeRobot 0.4.4 reads in robo with the values LeRobot's loader gives."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from robo.dataset.loader import WindowedDataset
from robo.dataset.validate import validate_dataset
from robo.dataset.writer import DatasetWriter

FIXTURE = Path(__file__).parent / "data" / "lerobot_0.4.4_tiny"


@pytest.fixture
def lerobot_dataset(tmp_path):
    dst = tmp_path / "ds"
    shutil.copytree(FIXTURE / "dataset", dst)
    return dst


def test_same_values_as_lerobot(lerobot_dataset, tmp_path):
    expected = json.loads((FIXTURE / "expected.json").read_text())
    ds = WindowedDataset(lerobot_dataset, expected["delta_timestamps"], cache_dir=tmp_path / "cache")
    assert len(ds) == len(expected["items"]) == 14
    for want in expected["items"]:
        got = ds[want["index"]]
        for key in ("index", "episode_index", "frame_index", "task"):
            assert got[key] == want[key]
        assert got["timestamp"] == pytest.approx(want["timestamp"], abs=1e-6)
        np.testing.assert_array_equal(got["observation.state"].numpy(), np.float32(want["state"]))
        np.testing.assert_array_equal(got["action"].numpy(), np.float32(want["action"]))
        assert got["action_is_pad"].tolist() == want["action_is_pad"]
        assert got["observation.images.cam_is_pad"].tolist() == want["cam_is_pad"]
        img = (got["observation.images.cam"].numpy() * 255).round().astype(int)
        np.testing.assert_array_equal(img[:, :, ::7, ::7], np.asarray(want["cam_pixels"]))
        np.testing.assert_allclose(img.mean(axis=(2, 3)), np.asarray(want["cam_mean"]), atol=1e-9)


def test_validates_and_resumes(lerobot_dataset):
    report = validate_dataset(lerobot_dataset)
    assert report["ok"], report["errors"]
    w = DatasetWriter.open(lerobot_dataset)
    rng = np.random.default_rng(0)
    for i in range(5):
        w.add_frame({"observation.state": rng.normal(size=3).astype(np.float32),
                     "action": rng.normal(size=3).astype(np.float32),
                     "observation.images.cam": np.full((32, 32, 3), 10 * i, np.uint8)}, task="pick")
    assert w.save_episode() == 2
    w.close()
    report = validate_dataset(lerobot_dataset)
    assert report["ok"], report["errors"]
    assert report["episodes"] == 3 and report["frames"] == 19
    # LeRobot's MP4 is left as it was; robo's episode starts a file of its own.
    videos = sorted(p.name for p in (lerobot_dataset / "videos" / "observation.images.cam").glob("*/*.mp4"))
    assert videos == ["file-000.mp4", "file-001.mp4"]
