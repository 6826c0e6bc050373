"""Bad input is one line naming the file and the key; a failed import leaves nothing behind."""

from __future__ import annotations

import hashlib
import json
import re
import sys

import h5py
import numpy as np
import pytest
from import_helpers import frames_of, options, write_aloha, write_mp4, write_robomimic, write_v21
from robo_testing import robo

from robo.dataset.importers import import_dataset
from robo.dataset.synthetic import make_dataset
from robo.errors import RoboError


def fails(source, match: str, tmp_path, **values) -> str:
    """Import `source`; assert a one-line RoboError matching `match` and no dataset written."""
    out = tmp_path / "raw"
    with pytest.raises(RoboError) as info:
        import_dataset(options(source, **values), dataset=out)
    message = str(info.value)
    assert "\n" not in message and re.search(match, message), message
    assert not out.exists() and not [p for p in tmp_path.iterdir() if ".import-" in p.name]
    return message


def replace(path, key: str, value) -> None:
    """Rewrite one array of an HDF5 file (a shorter one, another shape)."""
    with h5py.File(path, "a") as f:
        del f[key]
        if value is not None:
            f.create_dataset(key, data=value)


def tree(root) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


# ----------------------------------------------------------------------------- ALOHA
def test_aloha_missing_key(tmp_path):
    write_aloha(tmp_path / "aloha", lengths=(6, 6))
    replace(tmp_path / "aloha" / "episode_1.hdf5", "/observations/qpos", None)
    fails(tmp_path / "aloha", r"aloha/episode_1.hdf5: /observations/qpos missing$", tmp_path)


def test_aloha_mismatched_lengths(tmp_path):
    write_aloha(tmp_path / "aloha", lengths=(6, 6))
    replace(tmp_path / "aloha" / "episode_1.hdf5", "/observations/qpos", np.zeros((5, 14), np.float32))
    fails(tmp_path / "aloha", r"episode_1.hdf5: /action has 6 rows, /observations/qpos has 5$", tmp_path)


def test_aloha_episodes_disagree_on_shapes(tmp_path):
    write_aloha(tmp_path / "aloha", lengths=(6, 6))
    replace(tmp_path / "aloha" / "episode_1.hdf5", "/action", np.zeros((6, 16), np.float32))
    fails(tmp_path / "aloha", r"episode_1.hdf5: /action has 16 columns, episode_0.hdf5 has 14$", tmp_path)


def test_aloha_unknown_camera(tmp_path):
    write_aloha(tmp_path / "aloha", lengths=(4,), cams=("top", "left_wrist"))
    fails(tmp_path / "aloha", r"episode_0.hdf5: import.cameras names camera 'tpo', not in the source "
          r"\(did you mean 'top'\?\)$", tmp_path, cameras={"tpo": "top"})


# ----------------------------------------------------------------------------- robomimic
def test_robomimic_missing_actions(tmp_path):
    write_robomimic(tmp_path / "demo.hdf5", lengths=(5, 5))
    replace(tmp_path / "demo.hdf5", "data/demo_1/actions", None)
    fails(tmp_path / "demo.hdf5", r"demo.hdf5: data/demo_1/actions missing$", tmp_path)


def test_robomimic_mismatched_lengths(tmp_path):
    write_robomimic(tmp_path / "demo.hdf5", lengths=(5, 6))
    replace(tmp_path / "demo.hdf5", "data/demo_1/obs/robot0_eef_pos", np.zeros((5, 3)))
    fails(tmp_path / "demo.hdf5", r"demo.hdf5: data/demo_1: actions has 6 rows, obs/robot0_eef_pos has 5$", tmp_path)


def test_robomimic_num_samples_disagrees(tmp_path):
    write_robomimic(tmp_path / "demo.hdf5", lengths=(5, 6))
    with h5py.File(tmp_path / "demo.hdf5", "a") as f:
        f["data/demo_0"].attrs["num_samples"] = 7
    fails(tmp_path / "demo.hdf5", r"demo.hdf5: data/demo_0: attrs num_samples is 7, actions has 5 rows$", tmp_path)


def test_robomimic_unknown_state_key(tmp_path):
    write_robomimic(tmp_path / "demo.hdf5", lengths=(5,))
    fails(tmp_path / "demo.hdf5", r"demo.hdf5: data/demo_0/obs/joint_pos missing$", tmp_path,
          state_keys=["joint_pos"])


# ----------------------------------------------------------------------------- LeRobot v2.1
def test_v21_wrong_codebase_version(tmp_path):
    write_v21(tmp_path / "v21", lengths=(4,))
    info = json.loads((tmp_path / "v21" / "meta" / "info.json").read_text())
    (tmp_path / "v21" / "meta" / "info.json").write_text(json.dumps({**info, "codebase_version": "v1.6"}))
    fails(tmp_path / "v21", r"v21/meta/info.json: codebase_version 'v1.6', expected v2.1 \(or v2.0\)$", tmp_path)


def test_v30_folder_needs_no_import(tmp_path):
    make_dataset(tmp_path / "v30", episodes=1, frames=3, cameras=(), codec="h264")
    fails(tmp_path / "v30", r"v30/meta/info.json: codebase_version v3.0: already LeRobot v3.0", tmp_path)


def test_v21_missing_column_and_episode_file(tmp_path):
    write_v21(tmp_path / "v21", lengths=(4, 4))
    data = tmp_path / "v21" / "data" / "chunk-000" / "episode_000001.parquet"
    import pyarrow.parquet as pq

    pq.write_table(pq.read_table(data).drop(["action"]), data)
    fails(tmp_path / "v21", r"episode_000001.parquet: column action missing$", tmp_path)
    data.unlink()
    fails(tmp_path / "v21", r"episode_000001.parquet: missing \(episode 1 of meta/episodes.jsonl\)$", tmp_path)


def test_v21_rows_disagree_with_episodes_jsonl(tmp_path):
    write_v21(tmp_path / "v21", lengths=(4, 5))
    path = tmp_path / "v21" / "meta" / "episodes.jsonl"
    path.write_text(path.read_text().replace('"length": 5', '"length": 6'))
    fails(tmp_path / "v21", r"episode_000001.parquet: 5 rows, meta/episodes.jsonl says length 6$", tmp_path)


# ----------------------------------------------------------------------------- layouts, source, atomicity
def test_unknown_layouts(tmp_path):
    with h5py.File(tmp_path / "other.hdf5", "w") as f:
        f.create_dataset("images", data=np.zeros((2, 4, 4, 3), np.uint8))
    fails(tmp_path / "other.hdf5", r"other.hdf5: unknown layout: neither data/demo_N \(robomimic\) nor "
          r"/observations and /action \(ALOHA\)", tmp_path)
    (tmp_path / "notes.txt").write_text("x")
    fails(tmp_path / "notes.txt", r"notes.txt: unknown layout: neither a dataset folder nor an .hdf5 file$", tmp_path)
    fails(tmp_path / "nowhere", r"nowhere: not found \(import.source\)$", tmp_path)


def test_library_names_the_file_for_an_unknown_layout(tmp_path):
    from robo.dataset.importers import layout_of

    # (the config schema rejects it before the library, see the CLI test below)
    with pytest.raises(RoboError, match=r"v21: unknown layout 'lerbot_v21' \(did you mean 'lerobot_v21'\?\)$"):
        layout_of(tmp_path / "v21", "lerbot_v21")


def test_missing_h5py_is_one_line_naming_the_extra(tmp_path, monkeypatch):
    write_aloha(tmp_path / "aloha", lengths=(2,))
    monkeypatch.setitem(sys.modules, "h5py", None)  # `import h5py` now raises ImportError
    fails(tmp_path / "aloha", r"reading HDF5 needs h5py: pip install -e '.\[hdf5\]'", tmp_path)


def test_a_failed_import_leaves_no_output_and_an_existing_dataset_untouched(tmp_path):
    # the second episode's video is short: found only while decoding, after the first was written
    write_v21(tmp_path / "v21", lengths=(6, 8))
    short = tmp_path / "v21" / "videos" / "chunk-000" / "observation.images.top" / "episode_000001.mp4"
    write_mp4(short, frames_of(1, 7, 0, 48, 64), 30)
    fails(tmp_path / "v21", r"episode_000001.mp4: 7 frames, the episode has 8 rows$", tmp_path)
    # the same over an existing dataset, with overwrite: it stays byte for byte
    old = make_dataset(tmp_path / "raw", episodes=2, frames=5, cameras=("top",), size=16, codec="h264")
    before = tree(old)
    with pytest.raises(RoboError, match=r"a dataset is already there; pass import.overwrite=true"):
        import_dataset(options(tmp_path / "v21"), dataset=old)
    with pytest.raises(RoboError, match="7 frames, the episode has 8 rows"):
        import_dataset(options(tmp_path / "v21", overwrite=True), dataset=old)
    write_aloha(tmp_path / "aloha", lengths=(6, 6))  # and a bad 2nd HDF5 episode, found before writing
    replace(tmp_path / "aloha" / "episode_1.hdf5", "/action", np.zeros((4, 14), np.float32))
    with pytest.raises(RoboError, match="episode_1.hdf5: /action has 4 rows"):
        import_dataset(options(tmp_path / "aloha", overwrite=True), dataset=old)
    assert tree(old) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [".raw.lock", "aloha", "raw", "v21"]
    # what a SIGKILLed import leaves (its hidden folder) goes with the next import into the same place
    (tmp_path / ".raw.import-999999" / "data").mkdir(parents=True)
    write_aloha(tmp_path / "good", lengths=(3,))
    import_dataset(options(tmp_path / "good", overwrite=True), dataset=old)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".raw.lock", "aloha", "good", "raw", "v21"]
    assert tree(old) != before


def test_cli_errors_are_one_line(project, tmp_path):
    r = robo("import", "tracking=off", cwd=project)
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "import.source is not set: robo import import.source=<file or folder>" in r.stderr
    r = robo("import", f"import.source={tmp_path}", "import.layout=lerbot_v21", "tracking=off", cwd=project)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "import.layout=lerbot_v21: unknown layout 'lerbot_v21' (did you mean 'lerobot_v21'?)" in r.stderr


@pytest.mark.parametrize(("key", "value", "says"), [
    ("data_path", "../outside/episode_{episode_index:06d}.parquet", "points outside the dataset folder"),
    ("data_path", "/etc/episode_{episode_index:06d}.parquet", "points outside the dataset folder"),
    ("data_path", "data/{episode_index.__class__}.parquet", r"uses \{episode_index.__class__\}"),
    ("data_path", "data/{episode_index!r}.parquet", r"uses \{episode_index!r\}"),
    ("data_path", "data/{secret}.parquet", r"uses \{secret\}; a data_path names only episode_chunk, episode_index"),
    ("video_path", "videos/{video_key}/../../../x/{episode_index}.mp4", "points outside the dataset folder"),
    ("video_path", "videos/{video_key[0]}/{episode_index}.mp4", r"uses \{video_key\[0\]\}"),
])
def test_v21_path_templates_from_info_json_cannot_leave_the_folder(tmp_path, key, value, says):
    """info.json's templates become paths: only their own fields, plainly, and inside the folder."""
    write_v21(tmp_path / "v21", lengths=(4,))
    info_path = tmp_path / "v21" / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info_path.write_text(json.dumps({**info, key: value}))
    message = fails(tmp_path / "v21", says, tmp_path)
    assert f"{key} {value!r}" in message


def test_v21_video_key_that_could_name_a_path_is_refused(tmp_path):
    write_v21(tmp_path / "v21", lengths=(4,))
    info_path = tmp_path / "v21" / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["features"]["observation.images/../../x"] = info["features"].pop("observation.images.top")
    info_path.write_text(json.dumps(info))
    fails(tmp_path / "v21", r"feature key 'observation.images/../../x' cannot name a folder", tmp_path)
