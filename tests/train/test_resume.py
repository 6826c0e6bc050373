"""train.resume: a run stopped half-way and resumed ends where an uninterrupted run ends."""

from __future__ import annotations

import dataclasses

import pytest
from robo_testing import preset, tiny_policy
from safetensors.torch import load_file

from robo.errors import RoboError
from robo.train.data import ResumableSampler, read_meta, windowed_dataset
from robo.train.trainer import fit, lr_factor


def test_sampler_stream_is_a_function_of_seed_and_step():
    full = list(ResumableSampler(10, 4, seed=3, start_step=0, end_step=6))
    tail = list(ResumableSampler(10, 4, seed=3, start_step=2, end_step=6))
    assert len(full) == 6 and all(len(b) == 4 for b in full)
    assert tail == full[2:]
    flat = [i for b in full for i in b]
    assert sorted(flat[:10]) == list(range(10))  # each pass is a permutation
    assert full != list(ResumableSampler(10, 4, seed=4, start_step=0, end_step=6))
    # two ranks share each step's samples: disjoint halves of the one-process batch of 8
    one = ResumableSampler(10, 8, seed=3, start_step=0, end_step=6)
    ranks = [ResumableSampler(10, 4, seed=3, start_step=0, end_step=6, rank=r, world=2) for r in (0, 1)]
    for a, b, both in zip(*ranks, one, strict=False):
        assert a + b == both


def test_warmup_then_cosine():
    assert lr_factor(0, 10, 100, 0.0) == pytest.approx(0.1)
    assert lr_factor(9, 10, 100, 0.0) == pytest.approx(1.0)
    assert lr_factor(55, 10, 100, 0.0) == pytest.approx(0.5)
    assert lr_factor(100, 10, 100, 0.1) == pytest.approx(0.1)


@pytest.mark.parametrize("name", ["bc", "act", "diffusion", "flow"])
def test_resume_equivalence(name, recorded, tmp_path):
    fps, features, stats = read_meta(recorded)
    # dropout and crops draw from the RNG too: its state must survive the resume
    cfg = tiny_policy(name, **({"dropout": 0.1} if name in ("bc", "act") else {"vision": {"crop": [28, 28]}}))
    ds = windowed_dataset(recorded, cfg.delta_timestamps(fps, features))
    base = preset("train", steps=12, batch_size=4, warmup_steps=2, log_every=3, save_every=3, seed=5)
    kw = dict(features=features, stats=stats, fps=fps, show_progress=False)
    full = fit(cfg, base, ds, out_dir=tmp_path / "full", **kw)
    fit(cfg, dataclasses.replace(base, stop_after=6), ds, out_dir=tmp_path / "half", **kw)
    assert load_file(str(tmp_path / "half" / "training_state.safetensors"))  # resumable state exists
    resumed = fit(cfg, dataclasses.replace(base, resume=True), ds, out_dir=tmp_path / "half",
                  curve_file=tmp_path / "curve.tsv", **kw)
    a, b = (load_file(str(tmp_path / d / "model.safetensors")) for d in ("full", "half"))
    diff = max((a[k] - b[k]).abs().max().item() for k in a)
    assert diff < 1e-5, diff
    assert resumed["final_loss"] == pytest.approx(full["final_loss"], rel=1e-4)
    rows = (tmp_path / "curve.tsv").read_text().splitlines()
    assert rows[0] == "step\tloss\tlr" and [r.split("\t")[0] for r in rows[1:]] == ["3", "6", "9", "12"]
    with pytest.raises(RoboError, match="already at step 12"):
        fit(cfg, dataclasses.replace(base, resume=True), ds, out_dir=tmp_path / "half", **kw)
    with pytest.raises(RoboError, match="batch_size"):
        fit(cfg, dataclasses.replace(base, resume=True, steps=20, batch_size=8), ds, out_dir=tmp_path / "half", **kw)


def test_resume_without_checkpoint_is_a_user_error(recorded, tmp_path):
    fps, features, stats = read_meta(recorded)
    cfg = tiny_policy("bc")
    with pytest.raises(RoboError, match="nothing to resume"):
        fit(cfg, preset("train", steps=4, resume=True), windowed_dataset(recorded, cfg.delta_timestamps(fps, features)),
            features=features, stats=stats, fps=fps, out_dir=tmp_path / "none", show_progress=False)


def test_a_streamed_run_resumes_to_the_same_weights(recorded, tmp_path):
    # streaming (no frame cache): the chunked shuffle is a function of (seed, step) too
    fps, features, stats = read_meta(recorded)
    cfg = tiny_policy("diffusion", vision={"crop": [28, 28]})
    base = preset("train", steps=8, batch_size=4, warmup_steps=2, log_every=2, save_every=2, seed=5)
    base = dataclasses.replace(base, loader=dataclasses.replace(base.loader, mode="stream", workers=2,
                                                                segment_frames=8, shuffle_segments=2))
    ds = windowed_dataset(recorded, cfg.delta_timestamps(fps, features), loader=base.loader)
    assert not ds.cached
    kw = dict(features=features, stats=stats, fps=fps, show_progress=False)
    full = fit(cfg, base, ds, out_dir=tmp_path / "full", **kw)
    fit(cfg, dataclasses.replace(base, stop_after=4), ds, out_dir=tmp_path / "half", **kw)
    resumed = fit(cfg, dataclasses.replace(base, resume=True), ds, out_dir=tmp_path / "half", **kw)
    a, b = (load_file(str(tmp_path / d / "model.safetensors")) for d in ("full", "half"))
    assert max((a[k] - b[k]).abs().max().item() for k in a) < 1e-5
    assert resumed["final_loss"] == pytest.approx(full["final_loss"], rel=1e-4)
    cached = fit(cfg, base, windowed_dataset(recorded, cfg.delta_timestamps(fps, features)),
                 out_dir=tmp_path / "cached", **kw)
    assert cached["final_loss"] != pytest.approx(full["final_loss"], rel=1e-6)  # another order: not a no-op
