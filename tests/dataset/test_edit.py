"""`robo edit` on datasets written by `robo record` (pick_place, two cameras): every operation checked
frame by frame against its input, the output validated, bad input refused in one line, kill -9 safe."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from robo_testing import ROOT, config, robo, run_stage

from robo.errors import RoboError

CAMS = ("observation.images.top", "observation.images.wrist")
ENV = {"MUJOCO_GL": "egl", "ROBO_PROJECT": str(ROOT)}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two recordings of pick_place at 32x32: 6 episodes (seed 0) and 3 (seed 5)."""
    from robo.console import set_quiet

    set_quiet(True)
    tmp = tmp_path_factory.mktemp("edit")
    out = {}
    for name, n, seed in (("a", 6, 0), ("b", 3, 5)):
        cfg = config(tmp, "env=pick_place", "env.image_size=32", f"record.episodes={n}", f"record.seed={seed}",
                     f"paths.raw_dataset={tmp / name}")
        run_stage("calibrate", cfg)
        run_stage("record", cfg)
        out[name] = tmp / name
    set_quiet(False)
    return out


def options(inputs, **ops):
    import dataclasses

    from robo.config import preset

    rename = ops.pop("rename_features", {})  # a new key of conf/'s {} (on the CLI: edit.rename_features={a: b})
    return dataclasses.replace(preset("edit", inputs=[str(p) for p in inputs], **ops), rename_features=rename)


def edit(inputs, out, **ops) -> dict:
    from robo.edit import edit as run

    return run(options(inputs, **ops), output=out)


def digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.md5(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and not p.name.endswith(".lock")}


def episode(root: Path, ep: int) -> dict:
    """Episode `ep` of a dataset: its data columns, task and decoded camera frames."""
    from robo.dataset.reader import DatasetMeta, load_columns
    from robo.dataset.video import decode_all

    meta = DatasetMeta(root)
    row = meta.episode(ep)
    cols = load_columns(meta)
    sel = cols["episode_index"] == ep
    out = {k: v[sel] for k, v in cols.items()}
    out["task"] = [meta.tasks[t] for t in out["task_index"]]
    for key in meta.video_keys:
        frames, times = decode_all(meta.video_file(ep, key))
        t0, t1 = row[f"videos/{key}/from_timestamp"], row[f"videos/{key}/to_timestamp"]
        keep = (times >= t0 - 1e-4) & (times < t1 - 1e-4)
        out[key] = frames[keep]
    out["metadata"] = meta.episode_metadata(ep)
    return out


def same_episode(a: dict, b: dict, renamed: dict | None = None) -> None:
    """Values, timestamps, tasks, metadata and every video frame equal (bookkeeping indices aside)."""
    renamed = renamed or {}
    for key, value in a.items():
        if key in ("index", "episode_index", "task_index"):
            continue
        other = b[renamed.get(key, key)]
        if key in ("task", "metadata"):
            assert value == other, key
        else:
            np.testing.assert_array_equal(value, other, err_msg=key)


def validated(root: Path) -> dict:
    from robo.dataset.validate import validate_dataset

    report = validate_dataset(root)
    assert report["ok"] and not report["warnings"], (report["errors"][:3], report["warnings"][:3])
    return report


def test_delete_by_index_and_range_cuts_the_videos_and_keeps_every_other_frame(recorded, tmp_path):
    before = digest(recorded["a"])
    figures = edit([recorded["a"]], tmp_path / "out", delete={"episodes": [1, "3:5"]})
    assert figures["episodes_out"] == 3 and figures["videos_remuxed"] == 2 and figures["videos_reencoded"] == 0
    for new, old in enumerate([0, 2, 5]):
        same_episode(episode(recorded["a"], old), episode(tmp_path / "out", new))
    validated(tmp_path / "out")
    assert digest(recorded["a"]) == before  # the input is untouched
    record = json.loads((tmp_path / "out" / "meta" / "robo_edit.json").read_text())
    from robo.lineage import content_hash

    assert record["inputs"][0]["dvc_md5"] == content_hash(recorded["a"])
    assert [e["episode"] for e in record["episodes"]] == [0, 2, 5]
    assert record["operations"]["delete"] == {"episodes": [1, "3:5"]}


def test_keeping_every_episode_hardlinks_the_files(recorded, tmp_path):
    figures = edit([recorded["a"]], tmp_path / "out")
    assert figures["data_linked"] == 1 and figures["videos_linked"] == 2 and figures["data_rewritten"] == 0
    src = recorded["a"] / "videos" / CAMS[0] / "chunk-000" / "file-000.mp4"
    assert os.path.samefile(src, tmp_path / "out" / "videos" / CAMS[0] / "chunk-000" / "file-000.mp4")
    validated(tmp_path / "out")


def test_keep_by_query_by_file_and_by_validate_findings(recorded, tmp_path):
    from robo.dataset.reader import DatasetMeta

    meta = DatasetMeta(recorded["a"])
    seeds = [meta.episode_metadata(e)["seed"] for e in range(6)]
    cut = sorted(seeds)[2]
    edit([recorded["a"]], tmp_path / "q", keep={"where": {"metadata.seed": {"le": cut}, "length": {"gt": 0}}})
    assert sorted(DatasetMeta(tmp_path / "q").episode_metadata(e)["seed"] for e in range(3)) == sorted(seeds)[:3]
    (tmp_path / "ids.txt").write_text("# reviewed\n0, 2\n4:6\n")
    edit([recorded["a"]], tmp_path / "f", keep={"file": str(tmp_path / "ids.txt")})
    assert [e["episode"] for e in json.loads((tmp_path / "f" / "meta" / "robo_edit.json").read_text())["episodes"]] \
        == [0, 2, 4, 5]
    report = {"errors": [], "warnings": [{"check": "data", "message": "episode 3: something odd"},
                                         {"check": "videos", "message": "videos/x: not referenced"}]}
    (tmp_path / "validate.json").write_text(json.dumps(report))
    # a list of selections is their union: episode 0, and every episode validate warned about
    edit([recorded["a"]], tmp_path / "v",
         delete=[{"episodes": [0]}, {"flagged": {"report": str(tmp_path / "validate.json"), "level": "warnings"}}])
    assert [e["episode"] for e in json.loads((tmp_path / "v" / "meta" / "robo_edit.json").read_text())["episodes"]] \
        == [1, 2, 4, 5]
    same_episode(episode(recorded["a"], 4), episode(tmp_path / "v", 2))


def test_split_is_deterministic_under_its_seed_and_partitions_the_episodes(recorded, tmp_path):
    def members(out):
        return {n: [e["episode"] for e in json.loads((out / n / "meta" / "robo_edit.json").read_text())["episodes"]]
                for n in ("train", "val")}

    for name, seed in (("s0", 0), ("s0again", 0), ("s1", 1)):
        edit([recorded["a"]], tmp_path / name, split={"train": 0.67, "val": 0.33}, seed=seed)
    a, b, c = members(tmp_path / "s0"), members(tmp_path / "s0again"), members(tmp_path / "s1")
    assert a == b and a != c
    assert len(a["train"]) == 4 and len(a["val"]) == 2 and sorted(a["train"] + a["val"]) == list(range(6))
    for n in ("train", "val"):
        validated(tmp_path / "s0" / n)
        for new, old in enumerate(a[n]):
            same_episode(episode(recorded["a"], old), episode(tmp_path / "s0" / n, new))
    edit([recorded["a"]], tmp_path / "sel", split={"train": {"episodes": ["0:5"]}, "val": {"episodes": [5]}})
    assert members(tmp_path / "sel") == {"train": [0, 1, 2, 3, 4], "val": [5]}


def test_merge_renumbers_merges_tasks_and_recomputes_stats(recorded, tmp_path):
    from robo.dataset.reader import DatasetMeta, load_columns
    from robo.dataset.stats import compute

    figures = edit([recorded["a"], recorded["b"]], tmp_path / "m", delete={"episodes": [7]})
    assert figures["episodes_out"] == 8 and figures["videos_linked"] == 2  # b's file is cut, a's linked
    for new, (src, old) in enumerate([("a", e) for e in range(6)] + [("b", 0), ("b", 2)]):
        same_episode(episode(recorded[src], old), episode(tmp_path / "m", new))
    validated(tmp_path / "m")
    meta = DatasetMeta(tmp_path / "m")
    cols = load_columns(meta, ["index", "episode_index"])
    assert np.array_equal(cols["index"], np.arange(meta.total_frames))
    exact, _ = compute(meta, image_samples_per_episode=1000, bins=64)
    for key in ("action", "observation.state", "index", "episode_index"):
        for stat in ("min", "max", "mean", "std"):
            np.testing.assert_allclose(meta.stats[key][stat], exact[key][stat], rtol=1e-5, atol=1e-6,
                                       err_msg=f"{key} {stat}")


def test_remove_and_rename_features(recorded, tmp_path):
    from robo.dataset.reader import DatasetMeta

    edit([recorded["a"]], tmp_path / "r", remove_features=[CAMS[1]],
         rename_features={CAMS[0]: "observation.images.front"}, delete={"episodes": [0]})
    meta = DatasetMeta(tmp_path / "r")
    assert CAMS[1] not in meta.features and CAMS[0] not in meta.features
    assert sorted(p.name for p in (tmp_path / "r" / "videos").iterdir()) == ["observation.images.front"]
    assert not any(k.startswith(f"stats/{CAMS[1]}") or CAMS[1] in k for k in meta.episodes[0])
    validated(tmp_path / "r")
    a, b = episode(recorded["a"], 1), episode(tmp_path / "r", 0)
    a.pop(CAMS[1])
    same_episode(a, b, renamed={CAMS[0]: "observation.images.front"})


@pytest.mark.parametrize("ops, message", [
    ({"delete": {"episodes": [9]}}, r"edit.delete.episodes: episode 9 is not in the dataset \(it has episodes 0..5\)"),
    ({"keep": {"where": {"lenght": {"lt": 3}}}},
     r"edit.keep.where.lenght: no such episode field \(did you mean 'length'\?\)"),
    ({"keep": {"where": {"length": {"less": 3}}}}, r"edit.keep.where.length.less: unknown operator"),
    ({"keep": {"episodes": ["4:2"]}}, r"range '4:2' is outside"),
    ({"keep": {"epsiodes": [1]}}, r"edit.keep.epsiodes: not a selection part \(did you mean 'episodes'\?\)"),
    ({"delete": {"episodes": ["0:6"]}}, r"leave no episode"),
    ({"remove_features": ["observation.images.side"]}, r"edit.remove_features: no feature 'observation.images.side'"),
    ({"split": {"train": 0.8, "val": 0.4}}, r"edit.split: fractions must be in \(0, 1\] and sum to at most 1"),
])
def test_bad_operations_are_one_line_errors(recorded, tmp_path, ops, message):
    with pytest.raises(RoboError, match=message) as err:
        edit([recorded["a"]], tmp_path / "out", **ops)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "out").exists()


def test_a_merge_mismatch_names_the_first_difference(recorded, tmp_path):
    cfg = config(tmp_path, "env=pick_place", "env.image_size=24", "record.episodes=1",
                 f"paths.raw_dataset={tmp_path / 'small'}")
    run_stage("calibrate", cfg)
    run_stage("record", cfg)
    with pytest.raises(RoboError, match=rf"{tmp_path / 'small'} cannot merge with .*: feature "
                                        r"'observation.images.top' shape \[24, 24, 3\] vs \[32, 32, 3\]"):
        edit([recorded["a"], tmp_path / "small"], tmp_path / "out")


def test_the_cli_edits_and_refuses_to_replace_a_dataset_it_did_not_write(recorded, tmp_path):
    out = robo("edit", f"edit.inputs=[{recorded['a']}]", "edit.delete={episodes: [0]}",
               f"paths.edited_dataset={tmp_path / 'cli'}", "tracking.enabled=false", cwd=ROOT, env=ENV)
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads((tmp_path / "cli" / "meta" / "info.json").read_text())["total_episodes"] == 5
    before = digest(recorded["b"])
    out = robo("edit", f"edit.inputs=[{recorded['a']}]", f"paths.edited_dataset={recorded['b']}",
               "tracking.enabled=false", cwd=ROOT, env=ENV)
    assert out.returncode != 0 and "a folder robo edit did not write is there" in out.stderr
    assert digest(recorded["b"]) == before


@pytest.mark.parametrize("point", ["edit.data", "edit.videos", "edit.swap"])
def test_a_killed_edit_leaves_no_output_and_the_previous_one_whole(recorded, tmp_path, point):
    out = tmp_path / "out"
    edit([recorded["a"]], out, delete={"episodes": [0]})
    before_in, before_out = digest(recorded["a"]), digest(out)
    args = ["edit", f"edit.inputs=[{recorded['a']}]", "edit.delete={episodes: [1, 2]}", f"paths.edited_dataset={out}",
            "tracking.enabled=false"]
    killed = subprocess.run([*robo_args(), *args], cwd=ROOT, env={**os.environ, **ENV, "ROBO_TEST_FAULTS": point},
                            capture_output=True, text=True, timeout=300)
    assert killed.returncode == -9, killed.stderr[-2000:]
    assert digest(recorded["a"]) == before_in and digest(out) == before_out
    assert robo(*args, cwd=ROOT, env=ENV).returncode == 0
    assert json.loads((out / "meta" / "info.json").read_text())["total_episodes"] == 4
    assert not list(tmp_path.glob(".out.tmp-*"))  # the next edit cleared what the killed one left


def robo_args() -> list[str]:
    from robo_testing import robo_cmd

    return robo_cmd()
