"""env=metaworld over the real metaworld package (run in .venv-metaworld; skipped without it):
Meta-World's own success signal, seeding, the expert, MT10's instructions, record + validate."""

from __future__ import annotations

import json

import numpy as np
import pytest

metaworld = pytest.importorskip("metaworld")

from robo_testing import preset, robo  # noqa: E402

from robo.env import make_env  # noqa: E402
from robo.env.metaworld import MT10, V3_TASKS  # noqa: E402

CLI = ["env=metaworld", "robot=direct", "tracking.enabled=false"]


def expert_episode(env, seed: int):
    """One expert episode: (states, actions, terminated flags, Meta-World's success flags, final info)."""
    obs, info = env.reset(seed=seed)
    expert = env.expert()
    expert.reset(obs, info, np.random.default_rng(seed))
    states, actions, done, mw_success = [obs["observation.state"]], [], [], []
    for _ in range(env.max_steps):
        a = expert.act(obs)
        obs, _, terminated, truncated, info = env.step(a)
        states.append(obs["observation.state"])
        actions.append(a)
        done.append(terminated)
        mw_success.append(bool(env.last_info["success"]))
        if terminated or truncated:
            break
    return np.array(states), np.array(actions), done, mw_success, info


def test_task_lists_are_metaworlds():
    import metaworld.env_dict as mw

    assert set(V3_TASKS) == set(mw.ALL_V3_ENVIRONMENTS)
    assert list(MT10) == list(mw.MT10_V3)


@pytest.mark.parametrize("task", ["drawer-open-v3", "pick-place-v3"])
def test_expert_succeeds_and_success_is_metaworlds_own(task):
    """The expert solves 3 seeds; replaying its actions in a bare metaworld env on the benchmark's
    same goal gives the same observations and the same success step."""
    env = make_env(preset("env", "metaworld", tasks=[task]))
    bench = metaworld.MT1(task, seed=0)  # the env's default benchmark_seed
    for seed in range(3):
        states, actions, done, mw_success, info = expert_episode(env, seed)
        assert info["is_success"] and done[-1] and done == mw_success, f"{task} seed {seed}"
        bare = bench.train_classes[task]()
        bare.set_task(bench.train_tasks[info["episode_metadata"]["goal_index"]])
        raw, _ = bare.reset()
        assert np.allclose(raw[:18], states[0][:18], atol=1e-5)
        success = []
        for a in actions:
            raw, _, _, _, mw_info = bare.step(a)
            success.append(bool(mw_info["success"]))
        assert success == mw_success
        assert np.allclose(raw[36:], states[-1][18:], atol=1e-5)  # the goal, last in both
        bare.close()
    env.close()


@pytest.mark.parametrize("goals", ["benchmark", "fresh"])
def test_same_seed_same_start_whatever_ran_before(goals):
    env = make_env(preset("env", "metaworld", tasks=["push-v3"], goals=goals))
    first, info = env.reset(seed=7)
    for _ in range(20):  # move the hand and the puck about
        env.step(np.array([1.0, -1.0, 0.5, 1.0]))
    other, _ = env.reset(seed=8)
    again, info2 = env.reset(seed=7)
    assert np.array_equal(first["observation.state"], again["observation.state"])
    assert info["episode_metadata"] == info2["episode_metadata"]
    assert not np.allclose(first["observation.state"], other["observation.state"])
    assert np.array_equal(env.hold_action(), [0, 0, 0, -1])  # reset: the hand open, no motion
    env.close()


def test_mt10_draws_tasks_with_instructions_and_swap_choices():
    from robo.dataset.instructions import render
    from robo.eval.rollout import ablate

    cfg = preset("env", "metaworld", tasks=list(MT10), goals="fresh")
    env = make_env(cfg)
    choices = env.instruction_choices()
    assert sorted(choices["goal"]) == sorted(MT10.values())
    seen = {}
    for seed in range(12):
        _, info = env.reset(seed=seed)
        meta = info["episode_metadata"]
        assert meta["goal"] == MT10[meta["benchmark_task"]]
        seen[meta["benchmark_task"]] = render(cfg.instructions[0], meta)
    assert len(set(seen.values())) == len(seen) >= 5  # distinct tasks, distinct instructions
    swapped, to = ablate("swap", cfg.instructions[1], {"goal": meta["goal"]}, choices, seed=3)
    assert to["goal"] != meta["goal"] and to["goal"] in choices["goal"] and swapped == f"please {to['goal']}"
    # what an episode realised: the goal of its own scene when it succeeded, else nothing
    *_, info = expert_episode(env, 0)
    assert info["is_success"] and env.realised([]) == {"goal": info["episode_metadata"]["goal"]}
    env.close()


def test_camera_renders_the_scene_at_image_size():
    env = make_env(preset("env", "metaworld", cameras=["corner"], image_size=64))
    obs, _ = env.reset(seed=0)
    img = obs["observation.images.corner"]
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8 and img.std() > 10
    assert env.features["observation.images.corner"]["shape"] == [64, 64, 3]
    env.close()


def test_record_via_cli_then_validate_passes(tmp_path, project):
    paths = [f"paths.raw_dataset={tmp_path / 'raw'}", f"paths.calibration={tmp_path / 'cal'}"]
    for stage in ("calibrate", "record", "validate"):
        extra = ["record.episodes=2"] if stage == "record" else []
        out = robo(stage, *CLI, *paths, *extra, cwd=project, timeout=120)
        assert out.returncode == 0, f"{stage}: {out.stderr[-2000:]}"
    info = json.loads((tmp_path / "raw" / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 2 and info["fps"] == 80
    assert info["features"]["action"]["names"] == ["dx", "dy", "dz", "gripper"]
    assert len(info["features"]["observation.state"]["names"]) == 21


def test_unknown_task_is_a_one_line_error(project):
    out = robo("compose", *CLI, "env.tasks=[drawer-opn-v3]", cwd=project, timeout=60)
    assert out.returncode != 0
    err = out.stderr.strip()
    assert "\n" not in err and "drawer-opn-v3" in err and "did you mean 'drawer-open-v3'" in err, err


def test_eval_of_a_tiny_policy_on_two_tasks_with_the_swap_ablation(tmp_path):
    """record -> stats -> train (bc, 10 steps) -> eval: Meta-World's success, instructed goals, swaps."""
    from robo_testing import config, run_stage, tiny_policy

    from robo.config import typed
    from robo.console import set_quiet
    from robo.dataset.stats import stats
    from robo.eval.evaluate import evaluate
    from robo.train.trainer import train

    set_quiet(True)
    try:
        cfg = config(tmp_path, *CLI, "env.tasks=[reach-v3,drawer-open-v3]", "env.goals=fresh",
                     "env.episode_seconds=0.5", "record.episodes=2")
        run_stage("calibrate", cfg)
        run_stage("record", cfg)
        stats(tmp_path / "raw", tmp_path / "dataset", image_samples_per_episode=1, bins=64)
        train(tiny_policy("bc", cameras=[]), preset("train", steps=10, batch_size=8, log_every=5, threads=1),
              dataset=tmp_path / "dataset", checkpoint=tmp_path / "ckpt", show_progress=False)
        ecfg = preset("eval", episodes=2, workers=1, videos=0, ablations=["swap"], ablation_episodes=1)
        figures = evaluate(tmp_path / "ckpt", typed(cfg.env), typed(cfg.robot), ecfg, dataset=tmp_path / "dataset",
                           calibration_dir=tmp_path / "cal", out=tmp_path / "out")
    finally:
        set_quiet(False)
    assert 0 <= figures["success_rate"] <= 1
    rows = [json.loads(line) for line in (tmp_path / "out" / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) == 3 and all(r["length"] <= 40 for r in rows)
    goals = set(MT10[t] for t in ("reach-v3", "drawer-open-v3"))
    assert all(r["instructed"]["goal"] in goals for r in rows)
    swap = next(r for r in rows if r["ablation"] == "swap")
    assert swap["instructed"]["goal"] in swap["instruction"]
