"""pick_place_multi: the named cube on the named pad — expert, failures, realised, images, config, CLI."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from robo_testing import preset
from robo_testing import robo as run_robo

from robo.env import make_env
from robo.errors import ConfigError

OFF = "tracking.enabled=false"


def play(env, seed: int, **goal):
    """One expert episode on `seed`, the expert told `goal` (e.g. object="red") instead of the
    episode's own; returns the final info."""
    obs, info = env.reset(seed=seed)
    told = {**info, "episode_metadata": {**info["episode_metadata"], **goal}}
    expert = env.expert()
    expert.reset(obs, told, np.random.default_rng(seed))
    for _ in range(env.max_steps):
        obs, _, terminated, truncated, info = env.step(expert.act(obs))
        if terminated or truncated:
            break
    return info


def test_expert_puts_the_named_cube_on_the_named_pad():
    env = make_env(preset("env", "pick_place_multi", cameras=[]))
    won, goals = 0, set()
    for seed in range(20):
        info = play(env, seed)
        meta = info["episode_metadata"]
        goals.add((meta["object"], meta["target"]))
        if info["is_success"]:
            won += 1
            assert env.realised([]) == {"object": meta["object"], "target": meta["target"]}, seed
            assert info["step"] < env.max_steps
    assert won >= 18, f"expert succeeded on {won}/20"
    assert {o for o, _ in goals} == {"red", "green", "blue"} and {t for _, t in goals} == {"left", "right"}


def test_roll_noise_turns_the_named_cubes_grasp_and_the_expert_still_places_it():
    exact = make_env(preset("env", "pick_place_multi", cameras=[]))
    noisy = make_env(preset("env", "pick_place_multi", cameras=[], expert_roll_noise=0.5))
    offsets = []
    for seed in range(4):
        obs, info = exact.reset(seed=seed)
        plain = exact.expert()
        plain.reset(obs, info, np.random.default_rng(seed))
        assert "roll_offset" not in plain.metadata
        info = play(noisy, seed)
        assert info["is_success"], seed
        obs, info = noisy.reset(seed=seed)
        expert = noisy.expert()
        expert.reset(obs, info, np.random.default_rng(seed))
        offset = expert.metadata["roll_offset"]
        assert abs(expert.metadata["grasp_yaw"] - plain.metadata["grasp_yaw"] - offset) < 1e-5
        offsets.append(offset)
    assert max(abs(o) for o in offsets) > 0.1  # drawn, not zero


def test_approach_noise_arrives_off_the_named_cube_then_moves_over_it_and_places_it():
    env = make_env(preset("env", "pick_place_multi", cameras=[], expert_approach_noise=0.03))
    exact = make_env(preset("env", "pick_place_multi", cameras=[]))
    misses = []
    for seed in range(3):
        obs, info = exact.reset(seed=seed)
        plain = exact.expert()
        plain.reset(obs, info, np.random.default_rng(seed))
        assert "approach_offset" not in plain.metadata  # no noise: the plan as before
        obs, info = env.reset(seed=seed)
        expert = env.expert()
        expert.reset(obs, info, np.random.default_rng(seed))
        offset = np.asarray(expert.metadata["approach_offset"])
        cube = env.cube_positions()[env.objects.index(info["episode_metadata"]["object"])][:2]
        grips = []
        for _ in range(env.max_steps):
            obs, _, terminated, truncated, info = env.step(expert.act(obs))
            grips.append(env.data.site_xpos[env._grip][:2].copy())
            if terminated or truncated:
                break
        assert info["is_success"], seed
        # one second in it is over the missed point, not the cube; 0.4 s later over the cube
        assert np.linalg.norm(grips[29] - (cube + offset)) < 0.005, seed
        assert np.linalg.norm(grips[29 + 12] - cube) < 0.005, seed
        misses.append(float(np.linalg.norm(offset)))
    assert max(misses) > 0.01  # drawn, not zero
    assert len(expert._plan) == len(plain._plan) + 12  # the move over the cube: 0.4 s at 30 fps


def test_an_expert_sent_to_another_cube_fails_early():
    env = make_env(preset("env", "pick_place_multi", cameras=[]))
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        meta = info["episode_metadata"]
        other = next(o for o in env.objects if o != meta["object"])
        info = play(env, seed, object=other)
        assert info["failure"] and not info["is_success"], seed
        assert info["step"] < env.max_steps  # the wrong cube on the pad ended it
        realised = env.realised([])
        assert realised == {"object": other, "target": meta["target"]} and realised["object"] != meta["object"]
        assert env.failure_mode() == "wrong_object"
        assert env.episode_details()["reached"] == other  # the cube it came down to
    # the right cube on the wrong pad is no success either
    _, info = env.reset(seed=2)
    meta = info["episode_metadata"]
    wrong_pad = next(t for t in env.targets if t != meta["target"])
    info = play(env, 2, target=wrong_pad)
    assert info["failure"] and not info["is_success"]
    assert env.realised([]) == {"object": meta["object"], "target": wrong_pad}
    assert env.failure_mode() == "wrong_target"


def test_reached_names_the_cube_the_gripper_came_down_to_grasped_or_not():
    env = make_env(preset("env", "pick_place_multi", cameras=[]))
    info = play(env, 3)
    assert info["is_success"] and env.episode_details()["reached"] == info["episode_metadata"]["object"]
    # a gripper that never closes still came down to the cube: missed_grasp, but reached it
    obs, info = env.reset(seed=4)
    expert = env.expert()
    expert.reset(obs, info, np.random.default_rng(4))
    for _ in range(60):
        action = np.array(expert.act(obs))
        action[-1] = env.home[-1]
        obs, *_ = env.step(action)
    assert env.episode_details()["reached"] == info["episode_metadata"]["object"]
    assert env.failure_mode() == "missed_grasp"
    env.reset(seed=4)  # an arm that stays home reached nothing
    for _ in range(10):
        env.step(env.home)
    assert env.episode_details()["reached"] is None


def pixel(env, camera: str, point) -> tuple[int, int]:
    """(row, column) of a world point in a camera's image."""
    cam = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    d = env.data.cam_xmat[cam].reshape(3, 3).T @ (np.asarray(point) - env.data.cam_xpos[cam])
    f = env.image_size / 2 / np.tan(np.radians(env.model.cam_fovy[cam]) / 2)
    return int(env.image_size / 2 - f * d[1] / -d[2]), int(env.image_size / 2 + f * d[0] / -d[2])


def test_each_cube_shows_its_colour_from_the_top_and_the_pads_are_grey():
    env = make_env(preset("env", "pick_place_multi", cameras=["top"]))
    for seed in (0, 1, 2):
        obs, info = env.reset(seed=seed)
        top = obs["observation.images.top"].astype(int)
        for name, p in zip(env.objects, env.cube_positions(), strict=True):
            rgb = top[pixel(env, "top", p + np.array([0, 0, env.cfg.cube_size / 2]))]
            assert int(np.argmax(rgb)) == ["red", "green", "blue"].index(name), (seed, name, rgb)
            assert rgb.max() - rgb.min() > 60, (seed, name, rgb)
        goal = env.objects.index(info["episode_metadata"]["object"])
        assert np.argmax(top[pixel(env, "top", env.cube_positions()[goal])]) == goal
        for xy in env.pad_positions():
            rgb = top[pixel(env, "top", [*xy, 0.002])]
            assert rgb.max() - rgb.min() < 15 and rgb.mean() < 170, rgb  # grey, darker than the table
    env.close()


def test_episodes_draw_goals_and_spaced_cubes_the_instructions_can_name():
    from robo.dataset.instructions import missing_fields, render

    cfg = preset("env", "pick_place_multi", cameras=[], episode_seconds=0.1)
    env = make_env(cfg)
    assert env.instruction_choices() == {"object": ["red", "green", "blue"], "target": ["left", "right"]}
    seen = set()
    for seed in range(60):
        _, info = env.reset(seed=seed)
        meta = info["episode_metadata"]
        seen.add((meta["object"], meta["target"]))
        xy = np.array([v[:2] for v in meta["cubes"].values()])
        gaps = np.linalg.norm(xy[:, None] - xy[None], axis=2)[np.triu_indices(3, 1)]
        assert gaps.min() >= cfg.cube_spacing and list(meta["cubes"]) == cfg.objects
        assert (xy[:, 0] >= cfg.cube_x[0]).all() and (xy[:, 0] <= cfg.cube_x[1]).all()
        np.testing.assert_allclose(env.pad_positions(), list(meta["pads"].values()), atol=1e-6)
        for t in [*cfg.instructions, *cfg.heldout_instructions]:
            assert missing_fields(t, meta) == []
    assert len(seen) == 6  # every cube with every pad
    assert render(cfg.instructions[0], meta) == f"put the {meta['object']} cube on the {meta['target']} pad"
    _, again = env.reset(seed=59)
    assert again["episode_metadata"] == meta


def test_realised_names_the_cube_on_a_pad_or_the_one_moved_furthest():
    env = make_env(preset("env", "pick_place_multi", cameras=[]))
    env.reset(seed=4)
    assert env.realised([]) == {}  # nothing moved
    q = env._qadr
    env.data.qpos[q[1]] += 0.005
    assert env.realised([]) == {}  # under a centimetre
    env.data.qpos[q[2]:q[2] + 3] += [0.0, 0.03, 0.05]  # lifted, held up
    assert env.realised([]) == {"object": "blue", "target": None}
    env.data.qpos[q[0]:q[0] + 2] = env.pad_positions()[1]  # red put on the right pad
    assert env.realised([]) == {"object": "red", "target": "right"}


@pytest.mark.parametrize(("values", "message"), [
    ({"targets": ["left"], "target_centers": [[0.11, 0.175]]}, r"env\.targets=\['left'\]: name at least two pads"),
    ({"objects": ["red", "pink"]}, r"env\.objects=.*unknown colour 'pink'"),
    ({"objects": ["red", "red"]}, r"env\.objects=.*names must differ"),
    ({"target_centers": [[0.11, 0.175]]}, r"env\.target_centers=.*one \[x, y\] per target"),
    ({"target_centers": [[0.15, 0.05], [0.11, -0.175]]}, r"pad 'left' overlaps the cubes' start region"),
    ({"target_centers": [[0.11, 0.175], [0.13, 0.19]]}, r"pads 'left' and 'right' overlap"),
    ({"cube_spacing": 0.01}, r"env\.cube_spacing=0\.01: .*overlap"),
])
def test_bad_values_are_rejected_on_one_line(values, message):
    with pytest.raises(ConfigError, match=message) as exc:
        preset("env", "pick_place_multi", **values)
    assert "\n" not in str(exc.value)


def test_record_through_the_cli_names_object_and_target(project):
    from robo.dataset.reader import DatasetMeta

    r = run_robo("record", "--cfg", "env=pick_place_multi", "env.objects=[red,pink]", OFF, cwd=project)
    assert r.returncode == 2 and "unknown colour 'pink'" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert run_robo("calibrate", "env=pick_place_multi", OFF, cwd=project).returncode == 0
    r = run_robo("record", "env=pick_place_multi", "record.episodes=2", "env.image_size=32", OFF, cwd=project)
    assert r.returncode == 0, r.stderr
    meta = DatasetMeta(project / "data/raw")
    assert meta.tasks == ["put the named cube on the named pad"]
    for ep in range(2):
        m = meta.episode_metadata(ep)
        assert m["object"] in ("red", "green", "blue") and m["target"] in ("left", "right") and m["success"]
        assert set(m["cubes"]) == {"red", "green", "blue"} and set(m["pads"]) == {"left", "right"}


def test_environment_state_holds_the_cubes_and_pads_where_they_are():
    env = make_env(preset("env", "pick_place_multi", cameras=[], environment_state=True))
    names = env.features["observation.environment_state"]["names"]
    assert names[:5] == ["red.x", "red.y", "red.z", "red.sin4yaw", "red.cos4yaw"] and names[-2:] == ["right_pad.x",
                                                                                                      "right_pad.y"]
    obs, info = env.reset(seed=4)
    meta, state = info["episode_metadata"], obs["observation.environment_state"]
    assert state.shape == (len(names),) and state.dtype == np.float32
    for i, colour in enumerate(env.objects):
        x, y, yaw = meta["cubes"][colour]
        assert np.allclose(state[5 * i:5 * i + 5], [x, y, 0.015, np.sin(4 * yaw), np.cos(4 * yaw)], atol=1e-4)
    assert np.allclose(state[15:], [*meta["pads"]["left"], *meta["pads"]["right"]], atol=1e-5)
    info = play(env, 4)  # the expert puts the named cube on its pad: its entry moves there, the others stay
    moved = env._observation()["observation.environment_state"]
    named, pad = env.objects.index(meta["object"]), 15 + 2 * env.targets.index(meta["target"])
    assert info["is_success"] and np.allclose(moved[5 * named:5 * named + 2], moved[pad:pad + 2], atol=0.03)
    others = [i for i in range(3) if i != named]
    assert all(np.allclose(moved[5 * i:5 * i + 3], state[5 * i:5 * i + 3], atol=0.005) for i in others)
    assert "observation.environment_state" not in make_env(preset("env", "pick_place_multi", cameras=[])).features


def test_record_keeps_the_environment_state_through_the_sim_robot(project):
    import pyarrow.parquet as pq

    assert run_robo("calibrate", "env=pick_place_multi", OFF, cwd=project).returncode == 0
    r = run_robo("record", "env=pick_place_multi", "env.environment_state=true", "record.episodes=1", "env.cameras=[]",
                 OFF, cwd=project)
    assert r.returncode == 0, r.stderr
    frames = pq.read_table(next((project / "data/raw/data").rglob("*.parquet"))).to_pydict()
    first = np.asarray(frames["observation.environment_state"][0])
    from robo.dataset.reader import DatasetMeta

    meta = DatasetMeta(project / "data/raw").episode_metadata(0)
    assert np.allclose(first[:2], meta["cubes"]["red"][:2], atol=1e-4)
    assert not np.allclose(frames["observation.environment_state"][-1], first, atol=0.01)  # a cube was moved


def test_a_scene_told_each_cube_in_turn_is_the_same_scene():
    env = make_env(preset("env", "pick_place_multi", cameras=[]))
    metas = [env.reset(seed=11, options={"goal_variant": v} if v else None)[1]["episode_metadata"] for v in range(3)]
    assert all(m["cubes"] == metas[0]["cubes"] and m["pads"] == metas[0]["pads"] for m in metas)
    assert sorted(m["object"] for m in metas) == ["blue", "green", "red"]
    assert len({m["target"] for m in metas}) == 1


def test_record_instructions_per_scene_records_one_scene_for_each_cube(project):
    from robo.dataset.reader import DatasetMeta

    assert run_robo("calibrate", "env=pick_place_multi", OFF, cwd=project).returncode == 0
    r = run_robo("record", "env=pick_place_multi", "record.episodes=6", "record.instructions_per_scene=3",
                 "env.cameras=[]", OFF, cwd=project)
    assert r.returncode == 0, r.stderr
    meta = DatasetMeta(project / "data/raw")
    eps = [meta.episode_metadata(e) for e in range(6)]
    for group in (eps[:3], eps[3:]):
        assert len({str(m["cubes"]) for m in group}) == 1 and len({m["seed"] for m in group}) == 1
        assert sorted(m["object"] for m in group) == ["blue", "green", "red"] and all(m["success"] for m in group)
    assert eps[0]["cubes"] != eps[3]["cubes"]
    r = run_robo("record", "env=obstacle", "record.instructions_per_scene=2", "record.overwrite=true", OFF, cwd=project)
    assert r.returncode != 0 and "record.instructions_per_scene=2: env obstacle cannot tell one scene another goal" \
        in r.stderr and len(r.stderr.strip().splitlines()) == 1
