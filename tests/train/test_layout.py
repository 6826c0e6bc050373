"""train.channels_last: the camera encoders in NHWC train the same model as the plain layout."""

from __future__ import annotations

import pytest
import torch
from robo_testing import preset, tiny_policy
from safetensors.torch import load_file
from torch.utils.data import default_collate

from robo.train.data import read_meta, windowed_dataset
from robo.train.trainer import fit


def _train(cfg, recorded, out, **train):
    fps, features, stats = read_meta(recorded)
    ds = windowed_dataset(recorded, cfg.delta_timestamps(fps, features))
    options = preset("train", steps=6, batch_size=4, warmup_steps=1, log_every=3, save_every=3, seed=2, **train)
    figures = fit(cfg, options, ds, out_dir=out, features=features, stats=stats, fps=fps, show_progress=False)
    return figures, load_file(str(out / "model.safetensors"))


@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_channels_last_trains_the_same_weights(name, recorded, tmp_path):
    cfg = tiny_policy(name)
    plain, a = _train(cfg, recorded, tmp_path / "plain", channels_last=False)
    fast, b = _train(cfg, recorded, tmp_path / "fast", channels_last=True)
    assert any(t.dim() == 4 for t in b.values())  # the case has convolution weights to lay out
    assert all(t.is_contiguous() for t in b.values())  # saved in the plain layout, loadable anywhere
    # Adam's normalised steps turn rounding in near-zero gradients into moves of up to lr a step, so
    # the weights are compared loosely here and the gradients tightly below
    diff = max((a[k] - b[k]).abs().max().item() for k in a)
    assert diff < 1e-3, diff
    assert fast["final_loss"] == pytest.approx(plain["final_loss"], rel=1e-3)


@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_channels_last_gives_the_same_gradients(name, recorded):
    fps, features, stats = read_meta(recorded)
    cfg = tiny_policy(name)
    batch = default_collate([windowed_dataset(recorded, cfg.delta_timestamps(fps, features))[i] for i in range(4)])
    grads = []
    for layout in (torch.contiguous_format, torch.channels_last):
        torch.manual_seed(0)
        model = cfg.build(features, stats).to(memory_format=layout)
        torch.manual_seed(1)  # the same noise draws
        loss, _ = model(batch)
        loss.backward()
        grads.append({n: p.grad.contiguous() for n, p in model.named_parameters() if p.grad is not None})
    plain, fast = grads
    scale = max(g.abs().max().item() for g in plain.values())  # some are zero but for rounding (softmax biases)
    for n, g in plain.items():
        assert torch.allclose(fast[n], g, rtol=1e-3, atol=1e-6 * scale), n


def test_default_is_channels_last():
    assert preset("train").channels_last is True


@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_no_nan_fill_trains_the_same_weights_bit_for_bit(name, recorded, tmp_path, monkeypatch):
    """Deterministic mode without torch's NaN fill of new tensors: no kernel reads memory it did not
    write, so the weights are those of a run with the fill."""
    from robo.train import trainer

    cfg = tiny_policy(name)
    _, fast = _train(cfg, recorded, tmp_path / "fast", channels_last=True)
    assert torch.utils.deterministic.fill_uninitialized_memory is False
    plain_deterministic = trainer._deterministic

    def with_fill(on: bool) -> None:
        plain_deterministic(on)
        torch.utils.deterministic.fill_uninitialized_memory = True

    monkeypatch.setattr(trainer, "_deterministic", with_fill)
    try:
        _, filled = _train(cfg, recorded, tmp_path / "filled", channels_last=True)
    finally:
        torch.utils.deterministic.fill_uninitialized_memory = False
    assert all(torch.equal(fast[k], filled[k]) for k in fast)


def test_compiled_step_trains_the_same_policy(recorded, tmp_path):
    """train.compile: the same weights within rounding, a checkpoint with the same names."""
    cfg = tiny_policy("bc")
    plain, a = _train(cfg, recorded, tmp_path / "plain", channels_last=True)
    compiled, b = _train(cfg, recorded, tmp_path / "compiled", channels_last=True, compile=True)
    assert set(a) == set(b)
    assert max((a[k] - b[k]).abs().max().item() for k in a) < 1e-4
    assert compiled["final_loss"] == pytest.approx(plain["final_loss"], rel=1e-3)
