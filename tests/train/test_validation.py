"""train.val_episodes: a validation loss on held-out episodes that leaves the training unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from robo_testing import preset, tiny_policy
from safetensors.torch import load_file

from robo.errors import RoboError
from robo.train.checkpoint import load_policy
from robo.train.data import read_meta, windowed_dataset
from robo.train.trainer import fit
from robo.train.validation import Validator, split_episodes


def test_the_held_out_episodes_are_spread_over_the_recording_and_never_trained_on():
    train, val = split_episodes(90, 10)
    assert val == [4, 13, 22, 31, 40, 49, 58, 67, 76, 85]
    assert sorted(train + val) == list(range(90)) and not set(train) & set(val)
    assert split_episodes(4, 0) == ([0, 1, 2, 3], [])
    assert split_episodes(4, 3)[1] == [0, 2, 3]
    with pytest.raises(RoboError, match=r"train.val_episodes=4: the dataset has 4 episodes"):
        split_episodes(4, 4)


def test_validating_leaves_the_weights_unchanged_and_reports_the_held_out_loss(recorded, tmp_path):
    fps, features, stats = read_meta(recorded)
    # crops and the noise draw from the RNG: a validation that touched it would change the weights
    cfg = tiny_policy("diffusion", vision={"crop": [28, 28]})
    full = windowed_dataset(recorded, cfg.delta_timestamps(fps, features))
    episodes, held_out = split_episodes(full.meta.total_episodes, 1)
    data, val = full.subset(episodes), full.subset(held_out)
    frames = {int(e) for e in val.batch(np.arange(len(val)))["episode_index"]}
    assert frames == set(held_out) and len(data) + len(val) == len(full)
    assert not {int(e) for e in data.batch(np.arange(len(data)))["episode_index"]} & frames
    base = preset("train", steps=8, batch_size=4, warmup_steps=2, log_every=2, save_every=4, seed=5,
                  val_episodes=1, val_every=4, val_batches=2)
    kw = dict(features=features, stats=stats, fps=fps, show_progress=False)
    plain = fit(cfg, base, data, out_dir=tmp_path / "plain", **kw)
    checked = fit(cfg, base, data, out_dir=tmp_path / "val", curve_file=tmp_path / "curve.tsv", val_dataset=val, **kw)
    a, b = (load_file(str(tmp_path / d / "model.safetensors")) for d in ("plain", "val"))
    assert max((a[k] - b[k]).abs().max().item() for k in a) == 0
    assert checked["final_loss"] == plain["final_loss"] and "final_val_loss" not in plain
    rows = [r.split("\t") for r in (tmp_path / "curve.tsv").read_text().splitlines()]
    assert rows[0] == ["step", "loss", "lr", "val_loss"]
    assert [r[0] for r in rows[1:] if r[3]] == ["4", "8"] and [r[3] for r in rows[1:] if r[0] in "26"] == ["", ""]
    values = [float(r[3]) for r in rows[1:] if r[3]]
    assert checked["final_val_loss"] == pytest.approx(values[-1], rel=1e-5)
    assert checked["best_val_loss"] == pytest.approx(min(values), rel=1e-5)
    assert checked["best_val_step"] == (4, 8)[int(np.argmin(values))]
    # the figure is the saved policy's loss on the held-out windows, with the same windows and noise
    policy = load_policy(tmp_path / "val")
    again = Validator(val, base.loader, 4, 2).loss(policy, lambda batch: batch, policy.device)
    assert again == pytest.approx(checked["final_val_loss"], rel=1e-5)
    # ... and not the training windows' loss
    assert Validator(data, base.loader, 4, 2).loss(policy, lambda batch: batch, policy.device) != pytest.approx(
        again, rel=1e-3)


def test_val_every_must_fall_on_a_logged_step():
    from robo.config import compose, validate
    from robo.errors import ConfigError

    with pytest.raises(ConfigError, match=r"train.val_every=30: 30 is not a multiple of log_every \(25\)"):
        validate(compose(["train.val_episodes=2", "train.val_every=30", "train.log_every=25"]))
    assert validate(compose(["train.val_every=30"])).train.val_every == 30  # no validation: no constraint
