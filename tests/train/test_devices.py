"""One CPU process trains without Lightning Fabric (its import costs seconds a stage) and ends with
the weights Fabric's loop gives; anything else goes through Fabric."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from robo_testing import preset, tiny_policy
from safetensors.torch import load_file

from robo.train import devices
from robo.train.data import read_meta, windowed_dataset
from robo.train.trainer import fit


@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_the_plain_loop_and_fabrics_give_the_same_weights(name, recorded, tmp_path, monkeypatch):
    fps, features, stats = read_meta(recorded)
    cfg = tiny_policy(name, **({"dropout": 0.1} if name == "act" else {"vision": {"crop": [28, 28]}}))
    ds = windowed_dataset(recorded, cfg.delta_timestamps(fps, features))
    base = preset("train", steps=8, batch_size=4, warmup_steps=2, log_every=2, save_every=4, seed=3, grad_clip=0.5)
    kw = dict(features=features, stats=stats, fps=fps, show_progress=False)
    made = []
    real = devices.runtime
    monkeypatch.setattr(devices, "runtime", lambda options: made.append(real(options)) or made[-1])
    plain = fit(cfg, base, ds, out_dir=tmp_path / "plain", **kw)
    monkeypatch.setattr(devices, "plain_fits", lambda options: False)
    fabric = fit(cfg, base, ds, out_dir=tmp_path / "fabric", **kw)
    assert isinstance(made[0], devices.Plain) and type(made[1]).__name__ == "Fabric"
    a, b = (load_file(str(tmp_path / d / "model.safetensors")) for d in ("plain", "fabric"))
    assert a.keys() == b.keys() and all((a[k] == b[k]).all() for k in a)  # bit for bit
    assert plain["final_loss"] == fabric["final_loss"]


def test_the_plain_loop_refuses_a_non_finite_gradient_as_fabric_does():
    import torch

    layer = torch.nn.Linear(2, 1)
    layer(torch.tensor([[float("inf"), 1.0]])).sum().backward()
    with pytest.raises(RuntimeError, match="non-finite"):
        devices.Plain().clip_gradients(layer, None, max_norm=1.0)


@pytest.mark.parametrize(("change", "plain"), [
    ({}, True), ({"accelerator": "cpu", "devices": 1}, True), ({"devices": 2}, False),
    ({"precision": "bf16-mixed"}, False), ({"strategy": "ddp"}, False), ({"num_nodes": 2}, False),
    ({"accelerator": "gpu"}, False)])
def test_fabric_is_used_wherever_it_does_something(change, plain):
    options = dataclasses.replace(preset("train"), **change)
    assert devices.plain_fits(options) is plain


def test_torchrun_or_slurm_processes_go_through_fabric(monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "2")
    assert not devices.plain_fits(preset("train"))
    monkeypatch.delenv("WORLD_SIZE")
    monkeypatch.setenv("SLURM_NTASKS", "4")
    assert not devices.plain_fits(preset("train"))


def test_a_default_cpu_run_never_imports_lightning(recorded, tmp_path):
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        from robo_testing import preset, tiny_policy
        from robo.train.data import read_meta, windowed_dataset
        from robo.train.trainer import fit
        fps, features, stats = read_meta({str(recorded)!r})
        cfg = tiny_policy("bc")
        ds = windowed_dataset({str(recorded)!r}, cfg.delta_timestamps(fps, features))
        fit(cfg, preset("train", steps=2, batch_size=4), ds, features=features, stats=stats, fps=fps,
            out_dir={str(tmp_path / "ckpt")!r}, show_progress=False)
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("lightning", "torchmetrics")))
    """))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout[-500:]
