"""robo validate: passes on a good dataset, names the problem on each kind of damage."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from robo.dataset import layout
from robo.dataset.validate import calibration_limits, raise_on_errors, validate_dataset
from robo.dataset.video import concat_videos
from robo.errors import RoboError

DATA = layout.data_path(0, 0)
TOP = layout.video_path("observation.images.top", 0, 0)


def edit_column(root, key, fn):
    path = root / DATA
    t = pq.read_table(path)
    col = layout.column_numpy(t.column(key)).copy()
    fn(col)
    arr = layout.to_arrow(col, {"dtype": str(col.dtype), "shape": list(col.shape[1:]) or [1]})
    pq.write_table(t.set_column(t.schema.get_field_index(key), key, arr), path)


def edit_info(root, fn):
    path = root / layout.INFO
    info = json.loads(path.read_text())
    fn(info)
    path.write_text(json.dumps(info))


def nan_action(root):
    edit_column(root, "action", lambda a: a.__setitem__((23, 2), np.nan))  # episode 1, frame 3


def truncate_parquet(root):
    p = root / DATA
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def missing_mp4(root):
    (root / TOP).unlink()


def truncate_mp4(root):
    p = root / TOP
    p.write_bytes(p.read_bytes()[: int(p.stat().st_size * 0.6)])


def one_frame_fewer(root):
    p = root / TOP
    tmp = p.with_name("cut.mp4")
    concat_videos([(p, 54)], tmp, 30)  # last episode (20 frames) loses its last frame
    tmp.replace(p)


def timestamp_jump(root):
    edit_column(root, "timestamp", lambda t: t.__setitem__(slice(27, 35), t[27:35] + 0.1))


def wrong_fps(root):
    edit_info(root, lambda i: i.__setitem__("fps", 25))


def task_without_task(root):
    edit_column(root, "task_index", lambda t: t.__setitem__(slice(40, 42), 7))


def shape_mismatch(root):
    edit_info(root, lambda i: i["features"]["action"].__setitem__("shape", [7]))


def dtype_mismatch(root):
    edit_info(root, lambda i: i["features"]["observation.state"].__setitem__("dtype", "float64"))


CASES = {
    "dtype_mismatch": (dtype_mismatch, ["'observation.state'", "float64"]),
    "nan_action": (nan_action, ["episode 1", "'action'", "NaN"]),
    "truncated_parquet": (truncate_parquet, [DATA, "unreadable parquet"]),
    "missing_mp4": (missing_mp4, [TOP, "missing"]),
    "truncated_mp4": (truncate_mp4, [TOP]),
    "one_frame_fewer": (one_frame_fewer, ["episode 2", "observation.images.top", "19 decoded frames", "20 rows"]),
    "timestamp_jump": (timestamp_jump, ["episode 1", "timestamp jumps", "frame 7"]),
    "wrong_fps": (wrong_fps, ["episode 0", "(30.00 fps) but meta/info.json says fps 25", "video.fps 30"]),
    "task_index_no_task": (task_without_task, ["episode 2", "task_index 7", "no task"]),
    "shape_mismatch": (shape_mismatch, ["'action'", "shape [6]", "[7]"]),
}


def test_good_dataset_passes(dataset):
    before = {p: p.stat().st_mtime_ns for p in dataset.rglob("*") if p.is_file()}
    report = validate_dataset(dataset)
    assert report["ok"], report["errors"]
    assert report["episodes"] == 3 and report["frames"] == 55
    assert {p: p.stat().st_mtime_ns for p in dataset.rglob("*") if p.is_file()} == before  # read-only
    raise_on_errors(report)


@pytest.mark.parametrize("case", sorted(CASES))
def test_damage_is_named(dataset, case):
    damage, words = CASES[case]
    damage(dataset)
    report = validate_dataset(dataset)
    assert not report["ok"]
    text = "\n".join(e["message"] for e in report["errors"])
    for w in words:
        assert w in text, f"{w!r} not in:\n{text}"
    with pytest.raises(RoboError, match="validate"):
        raise_on_errors(report)


def test_calibration_limits(dataset):
    # The synthetic actions are N(0, 1) in "radians": a range of +-0.5 rad must be exceeded.
    tpu = 4096 / (2 * np.pi)
    doc = {"motors": {f"joint_{i}": {"id": i + 1, "drive_mode": i % 2, "homing_offset": 0,
                                     "range_min": int(2047 - 0.5 * tpu), "range_max": int(2047 + 0.5 * tpu)}
                      for i in range(6)}}
    limits = calibration_limits(doc)
    assert limits["joint_0"] == pytest.approx((-0.5, 0.5), abs=3e-3)
    report = validate_dataset(dataset, calibration=limits)
    assert not report["ok"] and "outside the calibrated range" in report["errors"][0]["message"]
    wide = calibration_limits({"motors": {k: {**m, "range_min": 0, "range_max": 4095}
                                          for k, m in doc["motors"].items()}}, margin=1.0)
    assert validate_dataset(dataset, calibration=wide)["ok"]
