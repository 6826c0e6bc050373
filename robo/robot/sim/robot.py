"""The `sim` robot: a simulated arm of a MuJoCo task, driven through a simulated servo bus.

The host sees only what a real SO-100 host sees: raw encoder ticks of each servo, and goal
ticks it writes. Each unit (robot id) is assembled differently — encoder offset and counting
direction — so joint values are only right after calibration.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from robo.dataset.features import ENV_STATE, is_image
from robo.errors import RoboError
from robo.robot import calibration as calib
from robo.robot.base import Robot
from robo.robot.motors import (
    HALF_TURN,
    MotorCalibration,
    MotorSpec,
    SimMotorBus,
    identity_calibration,
    ticks_to_values,
    unit_parameters,
    values_to_ticks,
)

PINION_RADIUS = 0.008  # m: the gripper servo drives its fingers through a rack and pinion


def motor_specs(env) -> list[MotorSpec]:
    """The robot description of a task's arm: one servo per actuated joint, ids from 1."""
    specs = []
    for i, name in enumerate(env.joints):
        jid = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        slide = env.model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_SLIDE
        tpu = 4096 / (2 * math.pi * (PINION_RADIUS if slide else 1.0))
        lo, hi = env.joint_ranges[i]
        specs.append(MotorSpec(name=name, id=i + 1, lower=float(lo), upper=float(hi), ticks_per_unit=tpu))
    return specs


class SimRobot(Robot):
    """A robot over a task env. `reset(seed)` starts an episode (the sim's own call)."""

    def __init__(self, cfg, env, calibration_dir: str | Path):
        if not getattr(env, "servo_bus", True):
            raise RoboError(f"env={env.cfg.name} is commanded in its own action space, not through servos: "
                            "add robot=direct")
        self.cfg = cfg
        self.id = str(cfg.id)
        self.env = env
        self.robot_type = getattr(env, "robot_type", "sim")
        self.specs = motor_specs(env)
        self.calibration_file = calib.calibration_path(calibration_dir, self.id)
        self.calibration: dict[str, MotorCalibration] | None = None
        self.bus: SimMotorBus | None = None
        self.last_obs: dict | None = None
        self.last_info: dict = {}
        self.terminated = False
        self.truncated = False

    # ------------------------------------------------------------------ interface
    @property
    def motor_names(self) -> list[str]:
        return [s.name for s in self.specs]

    @property
    def is_connected(self) -> bool:
        return self.bus is not None

    @property
    def is_calibrated(self) -> bool:
        return self.calibration is not None

    def connect(self) -> None:
        units = unit_parameters(self.id, self.specs)
        self.bus = SimMotorBus(self.specs, units, stuck=list(self.cfg.stuck_motors))
        if self.calibration_file.is_file():
            hint = f"run `robo calibrate env={self.env.cfg.name} robot.id={self.id}`"
            self.calibration = calib.load(self.calibration_file, self.id, self.specs, hint)
        if self.last_obs is None:
            self.reset(seed=0)

    def require_calibration(self) -> None:
        if not self.is_calibrated:
            raise RoboError(
                f"robot {self.id!r} is not calibrated (no {self.calibration_file}): "
                f"run `robo calibrate env={self.env.cfg.name} robot.id={self.id}` first"
            )

    def get_observation(self) -> dict[str, np.ndarray]:
        q = self.read_joints()
        obs = {"observation.state": self.env.state_from_joints(q)}
        # the cameras, and what the simulator knows of the scene (a real robot's would need a tracker)
        obs.update({k: v for k, v in self.last_obs.items() if is_image(k) or k == ENV_STATE})
        return obs

    def send_action(self, action: np.ndarray) -> np.ndarray:
        self._check()
        self.require_calibration()
        goal = values_to_ticks(np.asarray(action, dtype=float), self.specs, self.calibration)
        self.bus.torque_enabled = True
        targets = self.bus.joints_from_goal(goal)
        self.last_obs, _, self.terminated, self.truncated, self.last_info = self.env.step(targets)
        return ticks_to_values(goal, self.specs, self.calibration).astype(np.float32)

    def disconnect(self) -> None:
        if self.bus is not None:
            self.bus.torque_enabled = False
        self.bus = None

    # ------------------------------------------------------------------ sim-only
    def reset(self, seed: int | None = None, options: dict | None = None) -> dict:
        """Start an episode of the task; returns the env's info (episode metadata)."""
        self.last_obs, self.last_info = self.env.reset(seed=seed, options=options)
        self.terminated = self.truncated = False
        return self.last_info

    def read_joints(self) -> np.ndarray:
        """Joint values as the host computes them from encoder ticks and its calibration."""
        self._check()
        raw = self.bus.raw_from_joints(self.env.joint_positions())
        cal = self.calibration or identity_calibration(self.specs)
        return ticks_to_values(raw, self.specs, cal)

    def _check(self) -> None:
        if self.bus is None:
            raise RoboError(f"robot {self.id!r} is not connected")

    # ------------------------------------------------------------------ calibration
    def calibrate(self, min_range_ticks: int = 200, sweep_seconds: float = 1.5) -> dict:
        """Homing at the middle of each range, then a sweep of each joint to both limits.

        In the sim the operator's hands are forces on the joints with the servos' torque off;
        contacts are off too (the arm is swept in the air, clear of the table).
        """
        self._check()
        env, m = self.env, self.env.model
        self.bus.torque_enabled = False
        saved = m.opt.disableflags
        m.opt.disableflags = saved | mujoco.mjtDisableBit.mjDSBL_ACTUATION | mujoco.mjtDisableBit.mjDSBL_CONTACT
        try:
            mids = np.array([s.mid for s in self.specs])
            self._pose(mids)
            raw_mid = self.bus.raw_from_joints(env.joint_positions())
            cal = {}
            for i, spec in enumerate(self.specs):
                offset = int(raw_mid[i]) - HALF_TURN
                up = self._sweep(i, +1.0, sweep_seconds) - offset
                self._pose(mids)
                down = self._sweep(i, -1.0, sweep_seconds) - offset
                self._pose(mids)
                # Pushed the positive way: do the ticks count up (drive mode 0) or down (1)?
                moved_up, moved_down = int(up[-1]) - HALF_TURN, int(down[-1]) - HALF_TURN
                drive_mode = 0 if moved_up >= 0 else 1
                least = max(min_range_ticks // 4, 5)
                if moved_up * moved_down < 0 and min(abs(moved_up), abs(moved_down)) < least:
                    side = "positive" if abs(moved_up) < abs(moved_down) else "negative"
                    raise RoboError(
                        f"motor {spec.name!r} (id {spec.id}) hardly moved towards its {side} limit "
                        f"({min(abs(moved_up), abs(moved_down))} ticks): the joint is blocked; free it "
                        "and run `robo calibrate` again")
                if moved_up * moved_down > 0:
                    raise RoboError(f"motor {spec.name!r} (id {spec.id}) moved the same way when pushed "
                                    "both ways: its encoder is not reading this joint; check the "
                                    "wiring and run `robo calibrate` again")
                lo = int(min(up.min(), down.min()))
                hi = int(max(up.max(), down.max()))
                jump = max(np.abs(np.diff(up)).max(initial=0), np.abs(np.diff(down)).max(initial=0))
                if jump > HALF_TURN:  # the encoder wrapped round: an offset outside the range
                    raise RoboError(f"motor {spec.name!r}: encoder reading wrapped during the sweep; "
                                    "re-seat the horn and run `robo calibrate` again")
                c = MotorCalibration(id=spec.id, drive_mode=drive_mode, homing_offset=offset,
                                     range_min=lo, range_max=hi)
                calib.check(spec, c, f"calibrating {self.id}", min_range_ticks=min_range_ticks)
                cal[spec.name] = c
        finally:
            m.opt.disableflags = saved
            self.reset(seed=0)
        self.calibration = cal
        calib.save(self.calibration_file, self.id, cal)
        return {"robot_id": self.id, "motors": {k: c.to_json() for k, c in cal.items()}}

    def _pose(self, q: np.ndarray) -> None:
        """The operator holds the arm still at joint positions q."""
        env, d = self.env, self.env.data
        d.qpos[env.qpos_adr] = q
        d.qvel[:] = 0.0
        d.qfrc_applied[:] = 0.0
        mujoco.mj_forward(env.model, d)

    def _sweep(self, i: int, direction: float, seconds: float) -> np.ndarray:
        """Push joint i towards one limit until it stops; the encoder ticks on the way."""
        env, m, d = self.env, self.env.model, self.env.data
        dof = env.qvel_adr[i]
        # A push strong enough to overcome damping, gentle enough not to crush the stop.
        force = 0.3 if self.specs[i].ticks_per_unit < 1000 else 1.0
        steps = int(seconds / m.opt.timestep)
        trace, still = [], 0
        for k in range(steps):
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[dof] = direction * force
            mujoco.mj_step(m, d)
            if k % 4 == 0:
                trace.append(int(self.bus.raw_from_joints(env.joint_positions())[i]))
            still = still + 1 if abs(d.qvel[dof]) < 1e-3 else 0
            if still > 30 and k > 60:
                break
        d.qfrc_applied[:] = 0.0
        return np.asarray(trace, dtype=np.int64)
