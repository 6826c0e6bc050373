"""The validate -> annotate -> stats stages through the real CLI on a small dataset."""

from __future__ import annotations

import json
import shutil

from robo_testing import robo

from robo.dataset.reader import LeRobotDataset


def test_validate_annotate_stats_cli(project, base_dataset):
    raw = project / "data" / "raw"
    shutil.copytree(base_dataset, raw)
    off = ["tracking=off", "validate.calibration=null"]  # no robo calibrate in this project
    r = robo("validate", *off, cwd=project)
    assert r.returncode == 0, r.stderr
    report = json.loads((project / "reports" / "validate.json").read_text())
    assert report["ok"] and report["episodes"] == 3
    r = robo("annotate", "annotate.source=template", "annotate.templates=['go {side} around the obstacle']",
             *off, cwd=project)
    assert r.returncode == 0, r.stderr
    assert "3 of 3 episodes changed" in r.stderr + r.stdout
    changes = json.loads((project / "data" / "annotated" / "meta" / "annotation_report.json").read_text())
    assert changes["episodes_changed"] == 3 and changes["changes"][1]["after"] == ["go right around the obstacle"]
    r = robo("stats", "stats.image_samples_per_episode=4", *off, cwd=project)
    assert r.returncode == 0, r.stderr
    ds = LeRobotDataset(project / "data" / "dataset")
    assert ds.meta.tasks == ["go left around the obstacle", "go right around the obstacle"]
    assert ds.meta.stats["observation.images.top"]["count"].tolist() == [12]
    r = robo("validate", "validate.dataset=data/dataset", *off, cwd=project)
    assert r.returncode == 0, r.stderr
    # A damaged dataset: non-zero exit with a one-line message naming the file.
    (raw / "videos" / "observation.images.wrist" / "chunk-000" / "file-000.mp4").unlink()
    r = robo("validate", *off, cwd=project)
    assert r.returncode != 0
    assert "videos/observation.images.wrist/chunk-000/file-000.mp4: missing" in r.stderr
    assert "Traceback" not in r.stderr
    assert not json.loads((project / "reports" / "validate.json").read_text())["ok"]
