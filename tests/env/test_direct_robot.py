"""robot=direct (the env's own actuators, no servo bus) on robo's own tasks, and the outside tasks'
one-line errors where their extra is not installed (the core environment)."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
from robo_testing import config as make_cfg
from robo_testing import run_stage


def test_direct_robot_sends_actions_unchanged_and_holds_still(tmp_path):
    from robo.env import make_env
    from robo.robot import make_robot

    cfg = make_cfg(tmp_path, "robot=direct", "env=obstacle")
    env = make_env(cfg.env)
    arm = make_robot(cfg.robot, env, str(tmp_path / "cal"))
    arm.connect()
    try:
        assert arm.is_calibrated and arm.motor_names == list(env.joints)
        arm.reset(seed=1)
        q = arm.read_joints()
        assert np.allclose(q, env.joint_positions())
        target = np.clip(q + 0.02, env.action_space.low, env.action_space.high)
        sent = arm.send_action(target)
        assert np.array_equal(sent, target.astype(np.float32))  # no tick quantisation, no calibration map
        assert np.allclose(env.data.ctrl[: len(env.joints)], target, atol=1e-6)
        wild = arm.send_action(np.full(len(env.joints), 1e3))
        assert np.array_equal(wild, env.action_space.high)  # clipped to the task's range
    finally:
        arm.disconnect()
        env.close()


def test_record_with_robot_direct_writes_an_empty_calibration_and_a_valid_dataset(tmp_path):
    cfg = make_cfg(tmp_path, "robot=direct", "env=obstacle", "record.episodes=2",
                   f"paths.validation={tmp_path / 'validate.json'}")
    run_stage("calibrate", cfg)
    doc = json.loads((tmp_path / "cal" / "direct_0.json").read_text())
    assert doc == {"robot_id": "direct_0", "robot": "direct", "motors": {}}
    out = run_stage("record", cfg)
    assert out["episodes"] == 2
    out = run_stage("validate", cfg)  # raises on an error
    assert out["episodes"] == 2 and out["errors"] == 0
    report = json.loads((tmp_path / "validate.json").read_text())
    # the calibration lists no motors: the joint-limit check is skipped, and says why
    assert not report["warnings"], report["warnings"]
    assert "robot=direct" in json.dumps(report["checks"]["calibration"]), report["checks"]


@pytest.mark.parametrize(("env", "extra", "module"), [("aloha_transfer_cube", "aloha", "gym_aloha"),
                                                      ("metaworld", "metaworld", "metaworld")])
def test_an_outside_task_without_its_extra_is_a_one_line_error(tmp_path, env, extra, module):
    from robo.env import make_env
    from robo.errors import RoboError

    if importlib.util.find_spec(module) is not None:
        pytest.skip(f"{module} is installed here (.venv-{extra})")
    cfg = make_cfg(tmp_path, f"env={env}", "robot=direct")
    with pytest.raises(RoboError, match=rf"^env={env} needs the {extra} extra .*bash scripts/setup.sh {extra}.*"
                                        rf"\.venv-{extra}$"):
        make_env(cfg.env)
