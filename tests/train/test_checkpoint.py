"""Checkpoint folders: safetensors + JSON, identical actions after loading, clear errors."""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from robo_testing import preset, tiny_policy

from robo.errors import RoboError
from robo.train import checkpoint as ckpt
from robo.train.data import read_meta, windowed_dataset
from robo.train.trainer import fit


@pytest.fixture(scope="module")
def trained(recorded, tmp_path_factory):
    """Each policy trained for a few steps on state + camera."""
    fps, features, stats = read_meta(recorded)
    out = {}
    for name in ("bc", "act", "diffusion", "flow"):
        cfg = tiny_policy(name)
        folder = tmp_path_factory.mktemp(name) / "ckpt"
        fit(cfg, preset("train", steps=6, batch_size=4, warmup_steps=1, log_every=3), windowed_dataset(
            recorded, cfg.delta_timestamps(fps, features)), features=features, stats=stats, fps=fps,
            out_dir=folder, dataset_info=ckpt.dataset_fingerprint(recorded), show_progress=False)
        out[name] = folder
    return out


@pytest.mark.parametrize("name", ["bc", "act", "diffusion", "flow"])
def test_save_load_gives_identical_actions(trained, recorded, name):
    folder = trained[name]
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [ckpt.CONFIG, ckpt.MODEL, ckpt.STATS, ckpt.STATE, ckpt.STATE_META])
    a, b = ckpt.load_policy(folder), ckpt.load_policy(folder)
    obs = {"observation.state": torch.randn(3, 4), "observation.images.top": torch.rand(3, 3, 32, 32)}
    first = a.predict_action_chunk(obs, torch.Generator().manual_seed(7))
    second = b.predict_action_chunk(obs, torch.Generator().manual_seed(7))
    assert torch.equal(first, second)
    if name in ("diffusion", "flow"):  # the noise seed matters, and is honoured
        other = b.predict_action_chunk(obs, torch.Generator().manual_seed(8))
        assert not torch.equal(first, other)
    config = json.loads((folder / ckpt.CONFIG).read_text())
    assert config["step"] == 6 and config["policy"]["name"] == name and config["fps"] == 30
    assert len(config["dataset"]["meta_sha256"]) == 64
    assert a.checkpoint_info["step"] == 6


@pytest.mark.parametrize("name", ["diffusion", "flow"])
def test_ema_weights_are_served(trained, name):
    from safetensors.torch import load_file

    folder = trained[name]
    served = load_file(str(folder / ckpt.MODEL))
    state = load_file(str(folder / ckpt.STATE))
    floats = [k for k, v in served.items() if v.dtype.is_floating_point]
    assert floats and all(torch.equal(served[k], state[f"ema/{k}"]) for k in floats)  # every float: the average
    assert any(not torch.equal(served[k], state[f"model/{k}"]) for k in floats)  # which differs from the raw weights
    loaded = ckpt.load_policy(folder).state_dict()
    assert all(torch.equal(loaded[k], served[k]) for k in floats)


# PROTO, GLOBAL, STACK_GLOBAL, REDUCE, BUILD, INST, OBJ: what a pickle that imports or calls uses
PICKLE_OPCODES = {b"\x80", b"c", b"\x93", b"R", b"b", b"i", b"o"}


def _pickle_stream(data: bytes) -> bool:
    """Whether `data` parses as a pickle that would import or call something (any protocol)."""
    import pickletools

    try:
        return any(op.code.encode("latin-1") in PICKLE_OPCODES for op, _, _ in pickletools.genops(data))
    except Exception:  # noqa: BLE001 - not a pickle at all
        return False


def test_checkpoint_never_pickles(trained):
    """Every weight file parses as safetensors (header JSON + raw tensors), every other file as
    JSON; none parses as a pickle of any protocol."""
    from safetensors import safe_open

    for folder in trained.values():
        for path in folder.iterdir():
            data = path.read_bytes()
            assert not _pickle_stream(data), path
            if path.suffix == ".safetensors":
                with safe_open(str(path), "pt") as f:
                    assert list(f.keys())
            else:
                assert path.suffix == ".json"
                json.loads(data)


def test_the_pickle_scan_catches_every_protocol():
    import pickle

    for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
        assert _pickle_stream(pickle.dumps(torch.nn.Linear(2, 2), protocol=protocol)), protocol
    assert not _pickle_stream(b'{"format": "robo"}')


def test_missing_stats_or_weights_fail_with_the_file_name(trained, tmp_path):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(trained["bc"], folder)
    (folder / ckpt.STATS).unlink()
    with pytest.raises(RoboError, match="stats.safetensors"):
        ckpt.load_policy(folder)
    with pytest.raises(RoboError, match="config.json"):
        ckpt.load_policy(tmp_path / "nothing")


def test_feature_check_names_the_mismatch(trained):
    policy = ckpt.load_policy(trained["bc"])
    feats = dict(policy.features)
    ckpt.check_features(policy.features, feats, [*policy.input_keys, "action"])
    feats["observation.state"] = {"dtype": "float32", "shape": [7]}
    with pytest.raises(RoboError, match=r"observation.state.*\[7\].*\[4\]"):
        ckpt.check_features(policy.features, feats, [*policy.input_keys, "action"])
    feats["observation.state"] = policy.features["observation.state"]
    del feats["observation.images.top"]
    with pytest.raises(RoboError, match="observation.images.top"):
        ckpt.check_features(policy.features, feats, [*policy.input_keys])


def test_dataset_fingerprint_reads_dvc_lock(recorded, tmp_path, monkeypatch):
    monkeypatch.chdir(recorded.parent)
    first = ckpt.dataset_fingerprint(recorded.name)
    assert "dvc_md5" not in first
    (recorded.parent / "dvc.lock").write_text(
        f"schema: '2.0'\nstages:\n  stats:\n    cmd: robo stats\n    outs:\n    - path: {recorded.name}\n"
        "      md5: 0123abcd.dir\n")
    try:
        assert ckpt.dataset_fingerprint(recorded.name)["dvc_md5"] == "0123abcd.dir"
    finally:
        (recorded.parent / "dvc.lock").unlink()
    assert ckpt.dataset_fingerprint(recorded.name)["meta_sha256"] == first["meta_sha256"]


def test_a_checkpoint_from_before_the_state_keys_loads_and_acts_the_same(trained, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(trained["diffusion"], old)
    config = json.loads((old / ckpt.CONFIG).read_text())
    for key in [*ckpt.ADDED_POLICY_KEYS, "environment_state"]:
        del config["policy"][key]
    (old / ckpt.CONFIG).write_text(json.dumps(config))
    obs = {"observation.state": torch.randn(3, 4), "observation.images.top": torch.rand(3, 3, 32, 32)}
    now = ckpt.load_policy(trained["diffusion"]).predict_action_chunk(obs, torch.Generator().manual_seed(7))
    before = ckpt.load_policy(old).predict_action_chunk(obs, torch.Generator().manual_seed(7))
    assert torch.equal(now, before)
    assert ckpt.read_config(old)["policy"]["state"] is True
    assert ckpt.read_config(old)["policy"]["environment_state"] is False  # its dataset had none
    # one from before environment_state was opt-in, on a dataset that had it: it read it, and still does
    config["features"]["observation.environment_state"] = {"dtype": "float32", "shape": [3], "names": None}
    (old / ckpt.CONFIG).write_text(json.dumps(config))
    assert ckpt.read_config(old)["policy"]["environment_state"] is True
