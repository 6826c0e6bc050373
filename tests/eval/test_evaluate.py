"""`robo eval` in-process on a tiny trained policy: the robot interface, seeds, failed runs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from robo_testing import config, preset, run_stage, tiny_policy

from robo.errors import RoboError


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A calibrated robot, 3 recorded obstacle episodes and a bc policy trained 10 steps on them."""
    from robo.console import set_quiet
    from robo.dataset.stats import stats
    from robo.train.trainer import train

    set_quiet(True)
    tmp = tmp_path_factory.mktemp("eval")
    cfg = config(tmp, "env=obstacle", "record.episodes=3")
    run_stage("calibrate", cfg)
    run_stage("record", cfg)
    stats(tmp / "raw", tmp / "dataset", image_samples_per_episode=1, bins=64)
    train(tiny_policy("bc", cameras=[]), preset("train", steps=10, batch_size=8, log_every=5, threads=1),
          dataset=tmp / "dataset", checkpoint=tmp / "ckpt", show_progress=False)
    yield tmp, cfg
    set_quiet(False)


def evaluate(tmp, cfg, out, rollouts=None, **options):
    from robo.config import typed
    from robo.eval.evaluate import evaluate

    ecfg = preset("eval", **{"episodes": 2, "workers": 1, "videos": 1, "overlay_demos": 2, "ablations": [],
                             **options})
    return evaluate(tmp / "ckpt", typed(cfg.env), typed(cfg.robot), ecfg, dataset=tmp / "dataset",
                    calibration_dir=tmp / "cal", out=out, rollouts=rollouts)


def test_eval_saves_its_rollouts_as_a_dataset_robo_edit_can_curate(trained):
    import dataclasses

    from robo.config import preset as node
    from robo.dataset.reader import DatasetMeta, load_columns
    from robo.dataset.validate import validate_dataset
    from robo.edit import edit

    tmp, cfg = trained
    evaluate(tmp, cfg, tmp / "saved", rollouts=tmp / "rollouts", save_dataset=True, workers=2, episodes=3, videos=0)
    episodes = [json.loads(line) for line in (tmp / "saved" / "episodes.jsonl").read_text().splitlines()]
    assert json.loads((tmp / "saved" / "metrics.json").read_text())["rollouts_saved"] == 3
    assert not (tmp / "saved" / "rollout-parts").exists()
    meta = DatasetMeta(tmp / "rollouts")
    report = validate_dataset(tmp / "rollouts")
    assert report["ok"], report["errors"][:3]
    by_seed = {e["seed"]: e for e in episodes}
    saved = [meta.episode_metadata(k) for k in range(meta.total_episodes)]
    assert sorted(m["seed"] for m in saved) == sorted(by_seed)  # both workers' episodes, each once
    for k, m in enumerate(saved):
        e = by_seed[m["seed"]]
        assert (m["success"], m.get("failure_mode"), m["length"]) == (e["success"], e["failure_mode"], e["length"])
        assert meta.episodes[k]["length"] == e["length"] and meta.episodes[k]["tasks"] == [e["instruction"]]
        assert m["checkpoint"] == str(tmp / "ckpt")
    cols = load_columns(meta, ["action", "episode_index"])
    assert cols["action"].shape == (sum(e["length"] for e in episodes), 2)
    from robo.view import view

    page = view(tmp / "rollouts", tmp / "rollouts.html").read_text()  # robo view shows each rollout's outcome
    assert page.count("success: ") == 3 and f"checkpoint: {tmp / 'ckpt'}" in page
    failed = sum(not e["success"] for e in episodes)
    assert page.count("failure_mode: ") == failed
    # the default place, paths.rollouts = <evaluation>/rollouts/dataset, is swapped in with the evaluation
    evaluate(tmp, cfg, tmp / "inside", rollouts=tmp / "inside" / "rollouts" / "dataset", save_dataset=True, videos=1)
    assert DatasetMeta(tmp / "inside" / "rollouts" / "dataset").total_episodes == 2
    assert len(list((tmp / "inside" / "rollouts").glob("*.mp4"))) == 1
    if failed:  # the DAgger loop's first step: the failures, to inspect and relabel
        ops = dataclasses.replace(node("edit", inputs=[str(tmp / "rollouts")]),
                                  keep={"where": {"metadata.success": False}})
        assert edit(ops, output=tmp / "failures")["episodes_out"] == failed


def test_eval_writes_metrics_episodes_rollouts_and_overlay(trained):
    tmp, cfg = trained
    figures = evaluate(tmp, cfg, tmp / "out")
    metrics = json.loads((tmp / "out" / "metrics.json").read_text())
    assert metrics["episodes"] == 2 and 0 <= figures["success_rate"] <= 1
    assert len((tmp / "out" / "episodes.jsonl").read_text().splitlines()) == 2
    assert len(list((tmp / "out" / "rollouts").glob("*.mp4"))) == 1
    assert (tmp / "out" / "overlay.png").stat().st_size > 1000
    assert metrics["inputs"] == {"observations": ["observation.state"], "task": None}  # the report's "reads"


def test_eval_overrides_inference_settings_and_records_them(trained):
    tmp, cfg = trained
    evaluate(tmp, cfg, tmp / "steps", n_action_steps=2, videos=0)
    metrics = json.loads((tmp / "steps" / "metrics.json").read_text())
    assert metrics["inference"] == {"n_action_steps": 2, "overridden": "n_action_steps"}
    evaluate(tmp, cfg, tmp / "plain", videos=0)
    plain = json.loads((tmp / "plain" / "metrics.json").read_text())["inference"]
    assert plain["overridden"] == "" and plain["n_action_steps"] != 2
    with pytest.raises(RoboError, match=r"eval.num_inference_steps=4: the bc policy .* has no num_inference_steps"):
        evaluate(tmp, cfg, tmp / "bad", num_inference_steps=4)
    with pytest.raises(RoboError, match=r"eval.rtc=true: the bc policy .* has no real-time chunking"):
        evaluate(tmp, cfg, tmp / "bad", rtc=True)


def test_a_failed_eval_leaves_the_previous_evaluation_whole(trained, monkeypatch):
    from robo.eval import evaluate as module

    tmp, cfg = trained
    evaluate(tmp, cfg, tmp / "keep")
    before = {p.relative_to(tmp / "keep"): p.read_bytes() for p in (tmp / "keep").rglob("*") if p.is_file()}

    def broken(results):  # fails after the rollouts wrote their videos
        raise RuntimeError("disk full while summarising")

    monkeypatch.setattr(module, "summarize", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        evaluate(tmp, cfg, tmp / "keep", episodes=3)
    after = {p.relative_to(tmp / "keep"): p.read_bytes() for p in (tmp / "keep").rglob("*") if p.is_file()}
    assert after == before  # the old metrics next to their own rollouts
    assert not list(tmp.glob(".keep.tmp-*"))


def test_eval_refuses_seeds_that_recorded_the_training_data(trained):
    from robo.dataset.reader import DatasetMeta

    tmp, cfg = trained
    seed = DatasetMeta(tmp / "dataset").episode_metadata(1)["seed"]
    with pytest.raises(RoboError, match=rf"eval seeds {seed}\.\.{seed} were used to record"):
        evaluate(tmp, cfg, tmp / "no", seed=seed - 1, episodes=3)


def test_named_seeds_replay_the_training_scenes_on_purpose(trained):
    """benchmarks/training_scenes.py: the recorded scenes, asked for by seed, are the episodes."""
    from robo.config import typed
    from robo.dataset.reader import DatasetMeta
    from robo.eval.evaluate import evaluate as run

    tmp, cfg = trained
    recorded = [DatasetMeta(tmp / "dataset").episode_metadata(ep)["seed"] for ep in (0, 2)]
    ecfg = preset("eval", episodes=5, workers=1, videos=0, overlay_demos=2, ablations=[])
    figures = run(tmp / "ckpt", typed(cfg.env), typed(cfg.robot), ecfg, dataset=tmp / "dataset",
                  calibration_dir=tmp / "cal", out=tmp / "scenes", seeds=recorded)
    episodes = [json.loads(line) for line in (tmp / "scenes" / "episodes.jsonl").read_text().splitlines()]
    assert sorted(e["seed"] for e in episodes) == sorted(recorded) and figures["episodes"] == 2


def test_eval_refuses_an_uncalibrated_robot(trained):
    tmp, _cfg = trained
    from robo.config import compose, validate

    other = validate(compose([f"paths.calibration={tmp / 'cal'}", "robot.id=never_calibrated", "env=obstacle",
                              "tracking.enabled=false"]))
    with pytest.raises(RoboError, match="never_calibrated.*not calibrated"):
        evaluate(tmp, other, tmp / "no")


def test_rollouts_go_through_the_servo_bus_like_recording(trained):
    """The action reaches the simulator as the bus's goal ticks: quantised to the encoder grid
    and clipped to the calibrated range, exactly as while recording."""
    import torch

    from robo.env import make_env
    from robo.eval.rollout import run_episode
    from robo.robot import make_robot

    tmp, cfg = trained
    env = make_env(cfg.env)
    robot = make_robot(cfg.robot, env, str(tmp / "cal"))
    robot.connect()
    sent = np.array([0.30001, 1.00003])  # between ticks

    class Constant:
        def reset(self):
            pass

        def select_action(self, obs, generator=None):
            return torch.tensor(sent[None], dtype=torch.float32)

    ctrl = []
    step = env.step
    env.step = lambda a: (ctrl.append(np.array(a)), step(a))[1]
    run_episode(robot, Constant(), seed=123456, task="t", latencies=[])
    assert ctrl and not np.allclose(ctrl[0], sent, atol=1e-9)  # not the raw action ...
    tpu = np.array([s.ticks_per_unit for s in robot.specs])
    assert np.abs(ctrl[0] - sent).max() * tpu.max() <= 1.0  # ... but within one tick of it
    robot.disconnect()
    env.close()


def test_each_episode_is_instructed_and_judged_on_the_side_it_took(trained):
    """Even episodes use the dataset's phrasings, odd ones the held-out ones; the instructed side
    is the one the expert would take on that seed; `followed` compares it with the side passed."""
    from robo.dataset.instructions import template_fields

    tmp, cfg = trained
    evaluate(tmp, cfg, tmp / "instr", episodes=4)
    episodes = [json.loads(x) for x in (tmp / "instr" / "episodes.jsonl").read_text().splitlines()]
    assert [e["phrasing"] for e in episodes] == ["seen", "heldout", "seen", "heldout"]
    seen = [t.replace("{expert_side}", side) for t in cfg.env.instructions for side in ("left", "right")]
    held = [t.replace("{expert_side}", side) for t in cfg.env.heldout_instructions for side in ("left", "right")]
    assert all(template_fields(t) == ["expert_side"] for t in cfg.env.instructions)
    for e in episodes:
        assert e["instruction"] in (seen if e["phrasing"] == "seen" else held), e["instruction"]
        assert isinstance(e["followed"], bool)
    metrics = json.loads((tmp / "instr" / "metrics.json").read_text())
    assert metrics["instruction_following_rate"] == sum(e["followed"] for e in episodes) / 4
    assert {"success_rate_seen", "success_rate_heldout", "instruction_following_rate_heldout"} <= set(metrics)
    assert not any("family" in e for e in episodes) and "heldout_families" not in metrics  # a task without


def test_held_out_episodes_take_each_phrasing_family_in_turn_and_each_is_reported(trained):
    """With env.heldout_families the held-out episodes rotate: heldout_instructions ("paraphrase"),
    then each family; metrics and the report give each family its own success rate."""
    from robo.eval.report import markdown

    tmp, _ = trained
    cfg = config(tmp, "env=obstacle", "record.episodes=3",
                 "+env.heldout_families.terse=['{expert_side}']",
                 "+env.heldout_families.twisted=['the {expert_side} way round the pole']")
    evaluate(tmp, cfg, tmp / "families", episodes=8, videos=0)
    episodes = [json.loads(x) for x in (tmp / "families" / "episodes.jsonl").read_text().splitlines()]
    held = [e for e in episodes if e["phrasing"] == "heldout"]
    assert [e["family"] for e in held] == ["paraphrase", "terse", "twisted", "paraphrase"]
    side = {e["seed"]: e["instructed"]["expert_side"] for e in held}
    assert held[1]["instruction"] == side[held[1]["seed"]]
    assert held[2]["instruction"] == f"the {side[held[2]['seed']]} way round the pole"
    assert all("family" not in e for e in episodes if e["phrasing"] == "seen")
    metrics = json.loads((tmp / "families" / "metrics.json").read_text())
    families = metrics["heldout_families"]
    assert list(families) == ["paraphrase", "terse", "twisted"]
    assert [families[f]["episodes"] for f in families] == [2, 1, 1]
    assert families["terse"]["success_rate"] == float(held[1]["success"])
    table = markdown([{**metrics, "policy": "bc"}])
    assert "| policy | seen | paraphrase | terse | twisted |" in table


def test_ablations_blank_the_instruction_or_swap_it_for_the_other_side(trained):
    """Ablation episodes replay the first seeds: blank -> no instruction, judged on the real one;
    swap -> the same phrasing naming the other side, judged on that side. Main figures exclude them."""
    tmp, cfg = trained
    evaluate(tmp, cfg, tmp / "abl", episodes=3, instructions="seen", ablations=["blank", "swap"],
             ablation_episodes=2, videos=0)
    episodes = [json.loads(x) for x in (tmp / "abl" / "episodes.jsonl").read_text().splitlines()]
    plain = {e["seed"]: e for e in episodes if e["ablation"] is None}
    blank = [e for e in episodes if e["ablation"] == "blank"]
    swap = [e for e in episodes if e["ablation"] == "swap"]
    assert len(plain) == 3 and len(blank) == len(swap) == 2
    assert [e["seed"] for e in swap] == sorted(plain)[:2]
    other = {"left": "right", "right": "left"}
    for b, s in zip(blank, swap, strict=True):
        real = plain[s["seed"]]
        assert b["instruction"] == "" and b["instructed"] == real["instructed"]
        assert s["instructed"] == {"expert_side": other[real["instructed"]["expert_side"]]}
        assert s["instruction"] == real["instruction"].replace(real["instructed"]["expert_side"],
                                                               s["instructed"]["expert_side"])
        side = s["realised"].get("expert_side")
        assert s["followed"] == (side == s["instructed"]["expert_side"])
    metrics = json.loads((tmp / "abl" / "metrics.json").read_text())
    assert metrics["episodes"] == 3
    assert metrics["ablation_swap"]["episodes"] == 2
    assert metrics["ablation_swap"]["instruction_following_rate"] == sum(e["followed"] for e in swap) / 2
    families = metrics["per_instruction"]
    assert sum(f["episodes"] for f in families.values()) == 3
    assert set(families) <= {"expert_side=left", "expert_side=right"}


def test_camera_codec_feeds_the_policy_frames_as_training_decoded_them(tmp_path):
    """eval.camera_codec: each camera frame reaches the policy through the recording's codec
    (one stream per camera and episode), not raw; the raw renders are left alone."""
    import torch

    from robo.dataset.video import CodecRoundTrip
    from robo.env import make_env
    from robo.eval.rollout import run_episode
    from robo.robot import make_robot

    cfg = config(tmp_path, "env=pick_place")
    run_stage("calibrate", cfg)
    env = make_env(cfg.env)
    robot = make_robot(cfg.robot, env, str(tmp_path / "cal"))
    robot.connect()
    raw, seen = [], []
    observe = robot.get_observation
    robot.get_observation = lambda: (raw.append(o := observe()), o)[1]

    class Enough(Exception):
        pass

    class Spy:
        def reset(self):
            pass

        def select_action(self, obs, generator=None):
            seen.append({k: v for k, v in obs.items() if k.startswith("observation.images.")})
            if len(seen) == 5:
                raise Enough
            return torch.zeros(1, len(robot.specs))

    codec = {"codec": "h264", "crf": 30, "gop": 2}
    with pytest.raises(Enough):
        run_episode(robot, Spy(), seed=123456, task="t", latencies=[], camera_codec=codec)
    cams = [k for k in raw[0] if k.startswith("observation.images.")]
    assert len(cams) == 2
    for cam in cams:
        trip = CodecRoundTrip(96, 96, env.fps, **codec)
        for obs, got in zip(raw, seen, strict=False):
            expected = torch.from_numpy(trip(obs[cam])).movedim(-1, -3).float().div(255.0)
            assert torch.equal(got[cam][0], expected)
            assert not torch.equal(got[cam][0], torch.from_numpy(obs[cam]).movedim(-1, -3).float().div(255.0))
    robot.disconnect()
    env.close()


def test_camera_codec_needs_a_dataset_recorded_by_robo(tmp_path):
    from robo.eval.evaluate import recorded_codec

    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "info.json").write_text(json.dumps({"codebase_version": "v3.0"}))
    with pytest.raises(RoboError, match=r"info.json records no robo.video_codec.*eval.camera_codec=false"):
        recorded_codec(tmp_path)
    (tmp_path / "meta" / "info.json").write_text(json.dumps({"robo": {"video_codec": "h264", "crf": 30, "gop": 2}}))
    assert recorded_codec(tmp_path) == {"codec": "h264", "crf": 30, "gop": 2}
