"""robo annotate (recorded / file / template) and robo stats (streaming recompute)."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
from robo_testing import preset

from robo.dataset import layout
from robo.dataset.annotate import annotate
from robo.dataset.reader import LeRobotDataset
from robo.dataset.statistics import StreamingStats
from robo.dataset.stats import stats
from robo.dataset.validate import validate_dataset
from robo.errors import ConfigError, RoboError

TOP = layout.video_path("observation.images.top", 0, 0)


def opts(**values):
    return preset("annotate", **values)


def test_template_annotation(base_dataset, tmp_path):
    out = tmp_path / "ann"
    s = annotate(base_dataset, out, opts(source="template", templates=["go {side} around the obstacle"]))
    assert s["episodes_changed"] == 3 and s["tasks_after"] == 2
    ds = LeRobotDataset(out)
    assert ds.meta.tasks == ["go left around the obstacle", "go right around the obstacle"]
    assert [ds[i]["task"] for i in (0, 25, 40)] == ["go left around the obstacle", "go right around the obstacle",
                                                      "go left around the obstacle"]
    assert ds.meta.episodes[1]["tasks"] == ["go right around the obstacle"]
    assert (out / TOP).stat().st_ino == (base_dataset / TOP).stat().st_ino  # video hardlinked
    assert validate_dataset(out)["ok"]
    src = LeRobotDataset(base_dataset)
    np.testing.assert_array_equal(ds.columns["action"], src.columns["action"])  # nothing else changed
    with pytest.raises(RoboError, match="episode 0 has no metadata key 'colour'"):
        annotate(base_dataset, tmp_path / "bad", opts(source="template", templates=["pick the {colour} cube"]))


@pytest.mark.parametrize("fmt", ["yaml", "csv"])
def test_file_annotation(base_dataset, tmp_path, fmt):
    path = tmp_path / f"tasks.{fmt}"
    if fmt == "yaml":
        path.write_text("0: stack the blocks\n2: 'open the drawer'\n")
    else:
        path.write_text("episode,task\n0,stack the blocks\n2,open the drawer\n")
    out = tmp_path / "ann"
    s = annotate(base_dataset, out, opts(source="file", file=str(path)))
    assert s["episodes_changed"] == 2
    ds = LeRobotDataset(out)
    assert [e["tasks"] for e in ds.meta.episodes] == [["stack the blocks"], ["push"], ["open the drawer"]]
    assert ds.meta.tasks == ["stack the blocks", "push", "open the drawer"]
    assert ds[45]["task"] == "open the drawer" and ds[22]["task"] == "push"
    assert validate_dataset(out)["ok"]
    # Re-running replaces the output version.
    annotate(base_dataset, out, opts(source="recorded"))
    assert LeRobotDataset(out).meta.tasks == ["reach", "push"]


def test_annotation_file_errors(base_dataset, tmp_path):
    bad = tmp_path / "t.csv"
    bad.write_text("ep,label\n0,x\n")
    with pytest.raises(RoboError, match="episode,task"):
        annotate(base_dataset, tmp_path / "o", opts(source="file", file=str(bad)))
    far = tmp_path / "t.yaml"
    far.write_text("9: x\n")
    with pytest.raises(RoboError, match=r"episodes \[9\] do not exist"):
        annotate(base_dataset, tmp_path / "o", opts(source="file", file=str(far)))
    with pytest.raises(ConfigError, match="annotate.source"):
        opts(source="llm")  # refused by the schema, before any work


def test_stats_recompute(base_dataset, tmp_path):
    out = tmp_path / "final"
    s = stats(base_dataset, out, image_samples_per_episode=5, bins=2048)
    assert s["episodes"] == 3 and s["image_frames_per_camera"] == 15
    ds = LeRobotDataset(out)
    table = ds.meta.stats
    a = ds.columns["action"].astype(np.float64)
    np.testing.assert_allclose(table["action"]["mean"], a.mean(0), rtol=1e-9)
    np.testing.assert_allclose(table["action"]["std"], a.std(0), rtol=1e-9)
    np.testing.assert_array_equal(table["action"]["min"], a.min(0))
    span = a.max(0) - a.min(0)
    for q, name in ((0.01, "q01"), (0.1, "q10"), (0.5, "q50"), (0.9, "q90"), (0.99, "q99")):
        # Histogram quantiles: within a bin or two of numpy's (same linear definition).
        np.testing.assert_allclose(table["action"][name], np.quantile(a, q, axis=0), atol=2 * span.max() / 2048)
    img = table["observation.images.top"]
    assert img["mean"].shape == (3, 1, 1) and 0 <= img["min"].min() and img["max"].max() <= 1
    assert img["count"].tolist() == [15]
    row = pq.read_table(out / layout.EPISODES_FILE).to_pylist()[1]
    np.testing.assert_allclose(row["stats/action/mean"], a[20:35].mean(0), rtol=1e-9)
    assert row["stats/action/count"] == [15]
    assert (out / layout.data_path(0, 0)).stat().st_ino == (base_dataset / layout.data_path(0, 0)).stat().st_ino
    assert validate_dataset(out)["ok"]


def test_streaming_stats_matches_numpy():
    rng = np.random.default_rng(0)
    x = rng.gamma(2.0, size=(20000, 3))
    s = StreamingStats(bins=4096)
    for chunk in np.array_split(x, 7):
        s.update(chunk)
    for chunk in np.array_split(x, 3):
        s.update_hist(chunk)
    r = s.result((3,))
    np.testing.assert_allclose(r["mean"], x.mean(0), rtol=1e-12)
    np.testing.assert_allclose(r["std"], x.std(0), rtol=1e-9)
    span = x.max(0) - x.min(0)
    for name, q in (("q01", 0.01), ("q50", 0.5), ("q99", 0.99)):
        np.testing.assert_allclose(r[name], np.quantile(x, q, axis=0), atol=2 * span.max() / 4096)


def test_stats_compacts_the_recordings_small_files(tmp_path):
    """Recorded with small files (cheap saves), the final version has files of LeRobot's sizes,
    with every frame, value and timestamp the same."""
    from robo.dataset.synthetic import make_dataset

    src = make_dataset(tmp_path / "raw", episodes=6, frames=[12, 15, 9, 20, 11, 14], cameras=("top", "wrist"),
                       codec="h264", max_file_mb=0.003, seed=3)
    assert len(list(src.glob("videos/observation.images.top/*/*.mp4"))) >= 3
    assert len(list(src.glob("data/*/*.parquet"))) >= 2
    out = stats(src, tmp_path / "final", image_samples_per_episode=3, bins=256, compact=True)
    dst = tmp_path / "final"
    assert out["files_merged"] > 0
    assert len(list(dst.glob("videos/observation.images.top/*/*.mp4"))) == 1
    assert len(list(dst.glob("data/*/*.parquet"))) == 1
    assert validate_dataset(dst)["ok"], validate_dataset(dst)["errors"][:3]
    a, b = LeRobotDataset(src), LeRobotDataset(dst)
    assert len(a) == len(b) == 81
    for i in range(len(a)):
        x, y = a[i], b[i]
        for key in ("observation.images.top", "observation.images.wrist", "action", "timestamp", "episode_index"):
            np.testing.assert_array_equal(np.asarray(x[key]), np.asarray(y[key]), err_msg=f"{key} at {i}")
    kept = stats(src, tmp_path / "linked", image_samples_per_episode=3, bins=256, compact=False)
    assert kept["files_merged"] == 0 and len(list((tmp_path / "linked").glob("data/*/*.parquet"))) >= 2
