"""benchmarks/policy_latency.py --checkpoint: a trained state-only checkpoint timed as it loads."""

from __future__ import annotations

import pytest
import torch
from robo_testing import load_benchmark, tiny_policy

from robo.policy import make_policy
from robo.train.checkpoint import load_policy, save_checkpoint

NAMES = [f"{e}.{v}" for e in ("red", "left_pad", "right_pad") for v in "xy"]
FEATS = {"observation.state": {"dtype": "float32", "shape": [2]},
         "observation.environment_state": {"dtype": "float32", "shape": [6], "names": NAMES},
         "action": {"dtype": "float32", "shape": [2]}}
STATS = {k: {"mean": [0.0] * n, "std": [1.0] * n, "min": [-1.0] * n, "max": [1.0] * n}
         for k, n in (("observation.state", 2), ("observation.environment_state", 6), ("action", 2))}


def test_a_checkpoint_is_timed_on_its_own_features_and_told_the_task(tmp_path):
    bench = load_benchmark("policy_latency")
    cfg = tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True, entity_grounding=True,
                      grounding_contrast=True, instruction_tokens=False)
    save_checkpoint(tmp_path / "vla", make_policy(cfg, FEATS, STATS), stats=STATS, fps=30, step=1)
    policy = load_policy(tmp_path / "vla").eval()
    obs = bench.checkpoint_obs(policy, str(tmp_path / "vla"), "put the red cube on the right pad")
    assert {k: tuple(v.shape) for k, v in obs.items() if k != "task"} == {
        "observation.state": (1, 2), "observation.environment_state": (1, 6)}
    assert obs["task"] == ["put the red cube on the right pad"]
    times = bench.time_chunks(policy, 4, obs)
    assert len(times) == 4 and all(t > 0 for t in times)
    # the instruction reaches the chunk: told the other pad, the same noise gives another chunk
    gen = torch.Generator
    left = policy.predict_action_chunk({**obs, "task": ["put the red cube on the left pad"]}, gen().manual_seed(0))
    right = policy.predict_action_chunk(obs, gen().manual_seed(0))
    assert not torch.equal(left, right)


def test_a_camera_checkpoint_is_refused_in_one_line():
    bench = load_benchmark("policy_latency")
    feats = {**FEATS, "observation.images.top": {"dtype": "video", "shape": [32, 32, 3],
                                                 "names": ["height", "width", "channels"]}}
    stats = {**STATS, "observation.images.top": {"mean": [[[0.5]]] * 3, "std": [[[0.2]]] * 3,
                                                  "min": [[[0.0]]] * 3, "max": [[[1.0]]] * 3}}
    policy = make_policy(tiny_policy("vla"), feats, stats)
    with pytest.raises(SystemExit, match="reads cameras.*times state-only checkpoints"):
        bench.checkpoint_obs(policy, "ck", "go")


def test_the_script_prints_the_checkpoints_row_with_its_goal_and_parameters(tmp_path, monkeypatch, capsys):
    bench = load_benchmark("policy_latency")
    cfg = tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True, entity_grounding=True)
    save_checkpoint(tmp_path / "vla", make_policy(cfg, FEATS, STATS), stats=STATS, fps=30, step=1)
    monkeypatch.setattr("sys.argv", ["policy_latency.py", "--policies", "--checkpoint", str(tmp_path / "vla"),
                                     "--repeats", "2", "--rounds", "1", "--task", "put the red cube on the left pad"])
    bench.main()
    out = capsys.readouterr().out
    assert "ckpt:vla: " in out and "M trainable" in out and "M frozen (all-MiniLM-L6-v2)" in out
    row = [line for line in out.splitlines() if line.startswith("ckpt:vla ")]
    assert len(row) == 1 and "<= 40 ms" in row[0], out  # judged against vla's goal
