"""Checkpoint saves are atomic and durable: a kill at any step of a save leaves a complete
checkpoint, the next save repairs the folder, and the last train.keep_checkpoints are kept."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from robo.train import checkpoint as ckpt

SAVE = textwrap.dedent("""
    import sys, torch
    from robo_testing import tiny_policy
    from robo.train.checkpoint import save_checkpoint
    feats = {"observation.state": {"dtype": "float32", "shape": [4]}, "action": {"dtype": "float32", "shape": [2]}}
    stats = {k: {"mean": [0.0] * n, "std": [1.0] * n, "min": [-1.0] * n, "max": [1.0] * n}
             for k, n in (("observation.state", 4), ("action", 2))}
    policy = tiny_policy("bc", cameras=[]).build(feats, stats)
    with torch.no_grad():
        for p in policy.parameters():
            p.fill_(float(sys.argv[2]))
    save_checkpoint(sys.argv[1], policy, stats=stats, fps=30, step=int(sys.argv[2]),
                    training_state={"x": torch.zeros(3)}, training_meta={"step": int(sys.argv[2])},
                    keep=int(sys.argv[3]))
""")


def save(directory: Path, step: int, keep: int = 2, crash: str | None = None) -> int:
    path = os.pathsep.join([str(Path(__file__).parents[1]), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path}
    if crash:
        env["ROBO_TEST_FAULTS"] = f"checkpoint.{crash}"
    return subprocess.run([sys.executable, "-c", SAVE, str(directory), str(step), str(keep)], env=env).returncode


def weights_step(folder: Path) -> int:
    from safetensors.torch import load_file

    return int(next(iter(load_file(str(folder / ckpt.MODEL)).values())).flatten()[0].item())


@pytest.mark.parametrize("point", ["files", "written", "exchanged", "archived", "done"])
def test_a_kill_at_any_step_of_a_save_leaves_a_complete_checkpoint(tmp_path, point):
    d = tmp_path / "ckpt"
    assert save(d, 1) == 0
    assert save(d, 2, crash=point) == -signal.SIGKILL
    found = ckpt.latest(d)  # readers: the newest complete checkpoint, without repairing
    step = ckpt.complete_step(found)
    assert step in (1, 2) and weights_step(found) == step
    assert ckpt.load_policy(d).checkpoint_info["step"] == step
    assert step == (2 if point in ("exchanged", "archived", "done") else 1)  # committed at the exchange
    ckpt.recover(d)  # the writer's repair: one folder, its history, nothing half-done
    assert not ckpt.saving_path(d).exists() and ckpt.complete_step(d) == step
    assert save(d, 3) == 0
    assert ckpt.complete_step(d) == 3 and [ckpt.complete_step(h) for h in ckpt.history(d)] == [step]


def test_keep_the_last_n(tmp_path):
    d = tmp_path / "ckpt"
    for step in range(1, 6):
        assert save(d, step, keep=3) == 0
    assert ckpt.complete_step(d) == 5
    assert [ckpt.complete_step(h) for h in ckpt.history(d)] == [4, 3]
    assert save(d, 6, keep=1) == 0
    assert ckpt.history(d) == []


def test_a_torn_file_is_not_a_checkpoint(tmp_path):
    d = tmp_path / "ckpt"
    assert save(d, 1) == 0 and save(d, 2) == 0
    model = d / ckpt.MODEL
    model.write_bytes(model.read_bytes()[:100])  # torn: the manifest's size no longer matches
    assert ckpt.complete_step(d) is None
    assert ckpt.complete_step(ckpt.latest(d)) == 1  # the history's copy


def test_every_file_and_folder_of_a_save_is_fsynced(tmp_path, monkeypatch):
    import torch
    from robo_testing import tiny_policy

    from robo import atomic

    synced: list[str] = []
    real = atomic.fsync_file
    monkeypatch.setattr(atomic, "fsync_file", lambda p: (synced.append(os.path.realpath(p)), real(p))[1])
    feats = {"observation.state": {"dtype": "float32", "shape": [4]}, "action": {"dtype": "float32", "shape": [2]}}
    stats = {k: {"mean": [0.0] * n, "std": [1.0] * n, "min": [-1.0] * n, "max": [1.0] * n}
             for k, n in (("observation.state", 4), ("action", 2))}
    policy = tiny_policy("bc", cameras=[]).build(feats, stats)
    d = tmp_path / "ckpt"
    for step in (1, 2):
        synced.clear()
        ckpt.save_checkpoint(d, policy, stats=stats, fps=30, step=step, training_state={"x": torch.zeros(1)},
                             training_meta={"step": step})
        names = {Path(p).name for p in synced}
        assert {ckpt.CONFIG, ckpt.MODEL, ckpt.STATS, ckpt.STATE, ckpt.STATE_META} <= names, names
        assert str(tmp_path) in synced  # the parent directory: the rename itself is durable


def test_a_new_run_does_not_inherit_an_earlier_runs_history(tmp_path):
    """Training again into the same folder (DVC reruns a stage): the history holds this run's
    checkpoints only, never a higher step of an earlier run that readers would prefer."""
    from robo_testing import preset, tiny_policy

    from robo.dataset.synthetic import make_dataset
    from robo.train.data import read_meta, windowed_dataset
    from robo.train.trainer import fit

    data = make_dataset(tmp_path / "ds", episodes=2, frames=20, cameras=(), dim=4, action_dim=2, codec="h264",
                        motion="bimodal")
    fps, features, stats = read_meta(data)
    policy = tiny_policy("bc", cameras=[])
    windows = windowed_dataset(data, policy.delta_timestamps(fps, features))
    d = tmp_path / "ckpt"
    for steps in (8, 4):
        fit(policy, preset("train", steps=steps, batch_size=4, save_every=2, log_every=2, keep_checkpoints=3),
            windows, features=features, stats=stats, fps=fps, out_dir=d, show_progress=False)
    assert ckpt.complete_step(d) == 4
    assert [ckpt.complete_step(h) for h in ckpt.history(d)] == [2]
