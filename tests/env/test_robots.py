"""The sim robot: encoder ticks per unit, calibration, the calibration file and its checks."""

from __future__ import annotations

import json

import numpy as np
import pytest
from robo_testing import preset

from robo.env import make_env
from robo.errors import RoboError
from robo.robot import make_robot
from robo.robot.motors import HALF_TURN, unit_parameters


@pytest.fixture(scope="module")
def pick_env():
    env = make_env(preset("env", "pick_place", cameras=[]))
    yield env
    env.close()


def robot_for(env, tmp_path, robot_id="arm_a", **kw):
    robot = make_robot(preset("robot", "sim", id=robot_id, **kw), env, str(tmp_path))
    robot.connect()
    return robot


def test_units_differ_per_robot_id_and_are_reproducible(pick_env):
    from robo.robot.sim.robot import motor_specs

    specs = motor_specs(pick_env)
    a, a2, b = (unit_parameters(i, specs) for i in ("arm_a", "arm_a", "arm_b"))
    assert a == a2
    assert a != b
    assert len({u.direction for u in a.values()} | {u.direction for u in b.values()}) == 2


def test_uncalibrated_robot_reads_wrong_angles_calibrated_reads_right(pick_env, tmp_path):
    robot = robot_for(pick_env, tmp_path)
    assert not robot.is_calibrated
    robot.reset(seed=3)
    truth = pick_env.joint_positions()
    wrong = robot.read_joints()
    assert np.abs(wrong - truth)[:5].max() > 0.2  # radians: meaningless without calibration
    doc = robot.calibrate()
    assert robot.is_calibrated
    for seed in (4, 5):
        robot.reset(seed=seed)
        pick_env.data.qpos[pick_env.qpos_adr] += np.linspace(-0.3, 0.3, 6) * [1, 1, 1, 1, 1, 0.02]
        truth = pick_env.joint_positions()
        tpu = np.array([s.ticks_per_unit for s in robot.specs])
        err_ticks = np.abs(robot.read_joints() - truth) * tpu
        assert err_ticks.max() <= 1.5, err_ticks  # quantisation only
    # the sweep found each joint's range and direction
    for spec in robot.specs:
        m = doc["motors"][spec.name]
        span = (m["range_max"] - m["range_min"]) / spec.ticks_per_unit
        assert (spec.upper - spec.lower) <= span <= 1.1 * (spec.upper - spec.lower)
        assert m["drive_mode"] == (0 if robot.bus.units[spec.name].direction > 0 else 1)
        assert m["range_min"] < HALF_TURN < m["range_max"]


def test_calibration_file_format_and_reload(tmp_path):
    env = make_env(preset("env", "obstacle"))
    robot = robot_for(env, tmp_path, "arm_x")
    robot.calibrate()
    doc = json.loads((tmp_path / "arm_x.json").read_text())
    assert set(doc) == {"robot_id", "motors"} and doc["robot_id"] == "arm_x"
    assert list(doc["motors"]) == ["shoulder", "elbow"]
    for i, m in enumerate(doc["motors"].values()):
        assert set(m) == {"id", "drive_mode", "homing_offset", "range_min", "range_max"}
        assert m["id"] == i + 1 and all(isinstance(v, int) for v in m.values())
    again = robot_for(env, tmp_path, "arm_x")
    assert again.is_calibrated and again.calibration == robot.calibration


def test_calibrated_robot_moves_to_commanded_joint_positions(tmp_path):
    env = make_env(preset("env", "obstacle"))
    robot = robot_for(env, tmp_path)
    with pytest.raises(RoboError, match="robo calibrate"):
        robot.send_action(np.zeros(2))
    robot.calibrate()
    robot.reset(seed=0)
    target = np.array([0.2, 1.0])  # hand well clear of the post
    for _ in range(45):
        sent = robot.send_action(target)
    np.testing.assert_allclose(sent, target, atol=2e-3)
    np.testing.assert_allclose(env.joint_positions(), target, atol=0.01)
    # goals beyond the calibrated range are clipped to it
    sent = robot.send_action(np.array([10.0, -10.0]))
    assert env.joint_ranges[0, 1] <= sent[0] < env.joint_ranges[0, 1] + 0.1
    assert env.joint_ranges[1, 0] - 0.1 < sent[1] <= env.joint_ranges[1, 0]


def test_calibration_catches_a_stuck_joint(tmp_path):
    env = make_env(preset("env", "obstacle"))
    robot = robot_for(env, tmp_path, stuck_motors=["elbow"])
    with pytest.raises(RoboError, match=r"'elbow'.*moved only 0 ticks"):
        robot.calibrate()
    assert not (tmp_path / "arm_a.json").exists()


def test_calibration_file_for_other_motors_is_rejected(tmp_path):
    robot_for(make_env(preset("env", "obstacle")), tmp_path).calibrate()
    with pytest.raises(RoboError, match="run `robo calibrate env=pick_place robot.id=arm_a`"):
        robot_for(make_env(preset("env", "pick_place", cameras=[])), tmp_path)


def test_implausible_calibration_file_is_rejected(tmp_path):
    env = make_env(preset("env", "obstacle"))
    robot_for(env, tmp_path).calibrate()
    path = tmp_path / "arm_a.json"
    doc = json.loads(path.read_text())
    doc["motors"]["shoulder"]["range_max"] = doc["motors"]["shoulder"]["range_min"] + 3
    path.write_text(json.dumps(doc))
    with pytest.raises(RoboError, match="moved only 3 ticks"):
        robot_for(env, tmp_path)
