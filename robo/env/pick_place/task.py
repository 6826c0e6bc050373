"""`pick_place`: an SO-100-like arm (5 joints and a parallel gripper) puts a cube in a bin.

The arm is built from MJCF primitives with SO-100 proportions: base pan, shoulder lift, elbow
flex, wrist flex, wrist roll and a gripper whose two fingers slide together (one servo, the
second finger follows through an equality constraint). At zero the upper arm is vertical, the
forearm points forward (+x) and the tool points down. Servos hold the links against gravity
(`gravcomp`), as stiff position-controlled servos do.

The scripted expert plans a top-down grasp: Cartesian keyframes (above the cube, at the cube,
lift, above the bin, lower, release), interpolated with a minimum-jerk profile and turned into
absolute joint targets by Jacobian IK at every control step.

`ArmTask` (the arm on its table) and the expert's `plan` are shared with `pick_place_multi`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robo.env.base import MujocoTask
from robo.env.ik import SiteIK, rot_z
from robo.env.render import visual_block
from robo.env.trajectory import min_jerk

ARM = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")
GRIP_OPEN = 0.032  # finger stroke when open (m, each side)
GRIP_CLOSED = 0.0  # target when closing: the force limit, not the position, sets the squeeze
BIN_HALF = 0.05  # bin outer half width
BIN_WALL = 0.004
BIN_HEIGHT = 0.035
BIN_FLOOR = 0.004
LIFTED = 0.02  # failure modes: a cube raised this far off the table was grasped (m)
IK_STRIDE = 3  # the expert solves IK on every third control step

# The arm on its table; a task puts its camera and objects in {scene}.
MODEL = """
<mujoco model="{model}">
  <compiler angle="radian"/>
  <option integrator="implicitfast" cone="elliptic" impratio="5"/>
  {visual}
  <default>
    <joint armature="0.005" damping="0.05" limited="true" solreflimit="0.004 1"/>
    <geom contype="0" conaffinity="0" density="600"/>
    <default class="solid">
      <geom contype="1" conaffinity="1" condim="4" friction="1.2 0.02 0.001"
            solref="0.004 1" solimp="0.95 0.99 0.001"/>
    </default>
  </default>
  <worldbody>
    <light pos="0.1 0 1.2" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.45 0.45 0.45"
           specular="0 0 0"/>
    <geom name="table" class="solid" type="plane" size="0.5 0.5 0.5" rgba="0.8 0.78 0.74 1"/>
{scene}
    <geom name="base" type="cylinder" size="0.04 0.025" pos="0 0 0.025" rgba="0.15 0.15 0.17 1"/>
    <body name="turret" pos="0 0 0.05" gravcomp="1">
      <joint name="shoulder_pan" axis="0 0 1" range="-2.0 2.0"/>
      <geom type="cylinder" size="0.03 0.02" pos="0 0 0.02" rgba="0.95 0.95 0.95 1"/>
      <body name="upper_arm" pos="0 0 0.04" gravcomp="1">
        <joint name="shoulder_lift" axis="0 1 0" range="-1.6 1.6"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.13" size="0.016" rgba="0.95 0.95 0.95 1"/>
        <body name="forearm" pos="0 0 0.13" gravcomp="1">
          <joint name="elbow_flex" axis="0 1 0" range="-2.2 2.2"/>
          <geom type="capsule" fromto="0 0 0 0.14 0 0" size="0.014" rgba="0.95 0.95 0.95 1"/>
          <body name="wrist" pos="0.14 0 0" gravcomp="1">
            <joint name="wrist_flex" axis="0 1 0" range="-2.0 2.0"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.03" size="0.013" rgba="0.2 0.2 0.22 1"/>
            <body name="hand" pos="0 0 -0.035" gravcomp="1">
              <joint name="wrist_roll" axis="0 0 1" range="-2.8 2.8"/>
              <geom type="box" size="0.014 0.048 0.008" pos="0 0 -0.008" rgba="0.95 0.95 0.95 1"/>
              <camera name="wrist" pos="0.03 0 -0.012" xyaxes="0 -1 0 1 0 0" fovy="75"/>
              <site name="grip" pos="0 0 -0.065"/>
              <body name="finger_l" pos="0 0 -0.033" gravcomp="1">
                <joint name="gripper" type="slide" axis="0 1 0" range="0 0.035"/>
                <geom name="finger_l" class="solid" type="box" size="0.011 0.004 0.022"
                      pos="0 0.004 -0.022" rgba="0.2 0.2 0.22 1" friction="1.5 0.02 0.001"/>
              </body>
              <body name="finger_r" pos="0 0 -0.033" gravcomp="1">
                <joint name="finger_r" type="slide" axis="0 -1 0" range="0 0.035"/>
                <geom name="finger_r" class="solid" type="box" size="0.011 0.004 0.022"
                      pos="0 -0.004 -0.022" rgba="0.2 0.2 0.22 1" friction="1.5 0.02 0.001"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="finger_l" body2="finger_r"/>
  </contact>
  <equality>
    <joint joint1="finger_r" joint2="gripper" polycoef="0 1 0 0 0" solref="0.005 1"/>
  </equality>
  <actuator>
    <position name="shoulder_pan" joint="shoulder_pan" kp="20" dampratio="1" ctrlrange="-2.0 2.0"/>
    <position name="shoulder_lift" joint="shoulder_lift" kp="40" dampratio="1" ctrlrange="-1.6 1.6"/>
    <position name="elbow_flex" joint="elbow_flex" kp="30" dampratio="1" ctrlrange="-2.2 2.2"/>
    <position name="wrist_flex" joint="wrist_flex" kp="12" dampratio="1" ctrlrange="-2.0 2.0"/>
    <position name="wrist_roll" joint="wrist_roll" kp="6" dampratio="1" ctrlrange="-2.8 2.8"/>
    <position name="gripper" joint="gripper" kp="300" dampratio="1" ctrlrange="0 0.035"
              forcelimited="true" forcerange="-5 5"/>
  </actuator>
</mujoco>
"""

SCENE = """\
    <camera name="top" pos="0.13 -0.04 0.62" xyaxes="1 0 0 0 1 0" fovy="42"/>
    <body name="bin" pos="0.1 -0.16 0">
      <geom class="solid" type="box" size="{bh} {bh} {bf}" pos="0 0 {bf}" rgba="0.25 0.45 0.75 1"/>
      <geom class="solid" type="box" size="{bw} {bh} {bz}" pos="{bx} 0 {bz}" rgba="0.25 0.45 0.75 1"/>
      <geom class="solid" type="box" size="{bw} {bh} {bz}" pos="-{bx} 0 {bz}" rgba="0.25 0.45 0.75 1"/>
      <geom class="solid" type="box" size="{bh} {bw} {bz}" pos="0 {bx} {bz}" rgba="0.25 0.45 0.75 1"/>
      <geom class="solid" type="box" size="{bh} {bw} {bz}" pos="0 -{bx} {bz}" rgba="0.25 0.45 0.75 1"/>
    </body>
    <body name="cube" pos="0.18 0 {ch}">
      <freejoint name="cube"/>
      <geom name="cube" class="solid" type="box" size="{ch} {ch} {ch}" mass="0.03" rgba="0.9 0.2 0.15 1"/>
    </body>"""


class ArmTask(MujocoTask):
    """The arm on its table, at home; subclasses put a camera and objects in `scene_xml()`."""

    joints = (*ARM, "gripper")
    robot_type = "sim_so100"
    model_name = "pick_place"

    def scene_xml(self) -> str:
        raise NotImplementedError

    def build_xml(self, fast_visual: bool = True) -> str:
        return MODEL.format(model=self.model_name, visual=visual_block(self.cfg.image_size, fast_visual),
                            scene=self.scene_xml())

    def __init__(self, cfg, fast_visual: bool = True):
        super().__init__(cfg, fast_visual)
        self._fingers = {self.mj_id(mujoco.mjtObj.mjOBJ_GEOM, g) for g in ("finger_l", "finger_r")}
        self._finger_r_adr = self.model.jnt_qposadr[self.mj_id(mujoco.mjtObj.mjOBJ_JOINT, "finger_r")]
        self.home = np.array([0.0, -0.55, 0.1, 0.45, 0.0, 0.01])  # tool down, clear of the cubes

    def mj_id(self, kind: mujoco.mjtObj, name: str) -> int:
        return mujoco.mj_name2id(self.model, kind, name)

    def free_joint(self, name: str) -> tuple[int, int]:
        """(qpos, qvel) addresses of a free joint."""
        j = self.mj_id(mujoco.mjtObj.mjOBJ_JOINT, name)
        return int(self.model.jnt_qposadr[j]), int(self.model.jnt_dofadr[j])

    def place_cube(self, qadr: int, xy: np.ndarray, yaw: float) -> None:
        """A cube's free joint at (x, y) on the table, turned by yaw."""
        self.data.qpos[qadr:qadr + 3] = [xy[0], xy[1], self.cfg.cube_size / 2]
        self.data.qpos[qadr + 3:qadr + 7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]

    def go_home(self) -> None:
        self.data.qpos[self.qpos_adr] = self.home
        self.data.qpos[self._finger_r_adr] = self.home[-1]
        self.data.ctrl[: len(self.joints)] = self.home

    # --- failure modes: what happened to the cube the task is about --------------------------------
    def watched_cube(self) -> tuple[int, int]:
        """(qpos address, geom) of the cube the episode must place."""
        raise NotImplementedError

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._max_lift = 0.0
        self._held_widths: list[float] = []  # finger opening at each step the lifted cube was held
        self._released_at: int | None = None
        return super().reset(seed=seed, options=options)

    def step(self, action):
        out = super().step(action)
        qadr, geom = self.watched_cube()
        lift = float(self.data.qpos[qadr + 2]) - self.cfg.cube_size / 2
        self._max_lift = max(self._max_lift, lift)
        if self._released_at is None and self._max_lift >= LIFTED:
            if self.touches_fingers(geom):
                if lift >= LIFTED:
                    self._held_widths.append(float(self.data.qpos[self._finger_r_adr]))
            else:
                self._released_at = self._step
        return out

    def episode_details(self) -> dict:
        """held_width: the median finger opening (m, each side) while the lifted cube was held, which
        is wider than half the cube's edge when it is held across its diagonal; released_at: the
        step it first left the fingers after the lift (None: never)."""
        widths = self._held_widths
        return {"held_width": round(float(np.median(widths)), 5) if widths else None,
                "released_at": self._released_at}

    def failure_mode(self) -> str:
        """fell_off_table | missed_grasp (never lifted 2 cm) | held_at_timeout | dropped (lifted,
        then let go short of the target)."""
        qadr, geom = self.watched_cube()
        z = float(self.data.qpos[qadr + 2])
        if z < -0.05:
            return "fell_off_table"
        if getattr(self, "_max_lift", 0.0) < LIFTED:
            return "missed_grasp"
        if self.touches_fingers(geom):
            return "held_at_timeout"
        return "dropped"

    def touches_fingers(self, geom: int) -> bool:
        for i in range(self.data.ncon):
            g = {int(self.data.contact[i].geom1), int(self.data.contact[i].geom2)}
            if geom in g and g & self._fingers:
                return True
        return False


class PickPlaceEnv(ArmTask):
    def scene_xml(self) -> str:
        h = BIN_HALF
        return SCENE.format(ch=self.cfg.cube_size / 2, bh=h, bw=BIN_WALL / 2, bz=BIN_HEIGHT / 2,
                            bf=BIN_FLOOR / 2, bx=h - BIN_WALL / 2)

    def __init__(self, cfg, fast_visual: bool = True):
        super().__init__(cfg, fast_visual)
        self._cube_body = self.mj_id(mujoco.mjtObj.mjOBJ_BODY, "cube")
        self._bin_body = self.mj_id(mujoco.mjtObj.mjOBJ_BODY, "bin")
        self._cube_geom = self.mj_id(mujoco.mjtObj.mjOBJ_GEOM, "cube")
        self._cube_qadr, self._cube_vadr = self.free_joint("cube")

    def _randomize(self, rng: np.random.Generator) -> dict:
        c = self.cfg
        cube = np.array([rng.uniform(*c.cube_x), rng.uniform(*c.cube_y)])
        yaw = float(rng.uniform(*c.cube_yaw))
        bin_xy = np.asarray(c.bin_center) + rng.uniform(-1, 1, 2) * np.asarray(c.bin_jitter)
        self.model.body_pos[self._bin_body, :2] = bin_xy
        self.place_cube(self._cube_qadr, cube, yaw)
        self.go_home()
        return {
            "cube": [round(float(v), 6) for v in cube], "cube_yaw": round(yaw, 6),
            "bin": [round(float(v), 6) for v in bin_xy],
        }

    def cube_position(self) -> np.ndarray:
        return self.data.qpos[self._cube_qadr:self._cube_qadr + 3].copy()

    def bin_position(self) -> np.ndarray:
        return self.model.body_pos[self._bin_body, :2].copy()

    def watched_cube(self) -> tuple[int, int]:
        return self._cube_qadr, self._cube_geom

    def cube_touches_fingers(self) -> bool:
        return self.touches_fingers(self._cube_geom)

    def _evaluate(self) -> tuple[bool, bool]:
        p = self.cube_position()
        inner = BIN_HALF - BIN_WALL - self.cfg.cube_size / 2 + 0.002
        inside = bool(np.all(np.abs(p[:2] - self.bin_position()) < inner))
        resting = p[2] < BIN_FLOOR + self.cfg.cube_size * 0.75
        v = self.data.qvel[self._cube_vadr:self._cube_vadr + 3]
        still = float(np.linalg.norm(v)) < 0.02
        success = inside and resting and still and not self.cube_touches_fingers()  # contacts last: slow
        fell = p[2] < -0.05
        return success, fell

    def expert(self) -> PickPlaceExpert:
        return PickPlaceExpert(self)


class PickPlaceExpert:
    """Top-down grasp planned in Cartesian space, executed as absolute joint targets."""

    def __init__(self, env: ArmTask):
        self.env = env
        self.ik = SiteIK(env.model, "grip", list(ARM))
        self.metadata: dict = {}
        self._plan = np.zeros((1, len(env.joints)), dtype=np.float32)
        self._t = 0

    modes: tuple[str, ...] = ()  # one way of doing the task

    def reset(self, obs: dict, info: dict, rng: np.random.Generator | None = None,
              mode: str | None = None) -> None:
        meta = info["episode_metadata"]
        # let go with the cube's bottom 1.5 cm above the wall: a release a little off centre
        # still falls inside, where one level with the wall top catches on it
        drop_z = BIN_HEIGHT + 0.015 + self.env.cfg.cube_size / 2 + 0.005
        self.plan(np.asarray(meta["cube"]), float(meta["cube_yaw"]), np.asarray(meta["bin"]), drop_z,
                  self.roll_offset(rng), self.approach_offset(rng))

    def roll_offset(self, rng: np.random.Generator | None) -> float:
        """The demo's grasp-roll offset (rad), N(0, env.expert_roll_noise); 0 without noise."""
        # Off-axis grasps, as a policy's imprecise roll makes them: the cube is held across its
        # diagonal (fingers wider apart than in any exact grasp) and the demo still carries it.
        noise = float(self.env.cfg.expert_roll_noise)
        return float(rng.normal(0.0, noise)) if noise > 0 and rng is not None else 0.0

    def approach_offset(self, rng: np.random.Generator | None) -> np.ndarray | None:
        """The demo's (x, y) miss of its first waypoint over the cube (m), N(0, env.expert_approach_noise)
        per axis; None without noise."""
        # A policy's first chunk aims from the start pose at a cube it has only seen, a few cm off;
        # demos that arrive off and then move over the cube show it how to correct from there.
        noise = float(self.env.cfg.expert_approach_noise)
        return rng.normal(0.0, noise, 2) if noise > 0 and rng is not None else None

    def plan(self, cube: np.ndarray, yaw: float, place: np.ndarray, drop_z: float, roll_offset: float = 0.0,
             approach_offset: np.ndarray | None = None) -> None:
        """Pick the cube at `cube` (x, y; turned by yaw), let go of it over `place` with the grip
        site at height drop_z; `roll_offset` (rad) turns the grasp off the cube's axis;
        `approach_offset` (x, y, m) first comes down over a point that far off and then moves over
        the cube."""
        env, c = self.env, self.env.cfg
        grasp_z = c.cube_size / 2 + 0.005
        carry_z = 0.10
        pan_cube = np.arctan2(cube[1], cube[0])
        # The cube is symmetric every quarter turn: grasp with the smallest wrist roll.
        k = np.round((pan_cube - yaw) / (np.pi / 2))
        grasp_yaw = yaw + k * np.pi / 2 + roll_offset
        place_yaw = grasp_yaw + np.arctan2(place[1], place[0]) - pan_cube  # same roll there
        q = env.home[: len(ARM)].copy()
        p0, _ = self.ik.forward(q)
        s = 1.0 / max(float(c.expert_speed), 1e-3)
        # (position, yaw, gripper target, seconds to get there, transport). Lift, carry and lower
        # are one move that never stops: a demo that halts in mid-air holding the cube leaves a
        # still state whose next move the policy must guess from one frame (act stalled there).
        hover = (cube[0], cube[1], grasp_z + 0.07)
        approach = [] if approach_offset is None else [
            ((cube[0] + approach_offset[0], cube[1] + approach_offset[1], hover[2]), grasp_yaw, GRIP_OPEN, 1.0 * s,
             False)]
        keys = [
            *approach,
            (hover, grasp_yaw, GRIP_OPEN, (0.4 if approach else 1.0) * s, False),
            ((cube[0], cube[1], grasp_z), grasp_yaw, GRIP_OPEN, 0.6 * s, False),
            ((cube[0], cube[1], grasp_z), grasp_yaw, GRIP_CLOSED, 0.35 * s, False),
            ((place[0], place[1], drop_z), place_yaw, GRIP_CLOSED, 2.0 * s, True),
            ((place[0], place[1], drop_z), place_yaw, GRIP_OPEN, 0.3 * s, False),
            ((place[0], place[1], carry_z), place_yaw, GRIP_OPEN, 0.45 * s, False),
        ]
        pos, yaw_now, grip = np.asarray(p0), 0.0, float(env.home[-1])
        plan, worst = [], 0.0
        for target, key_yaw, key_grip, seconds, transport in keys:
            target = np.asarray(target)
            n = max(int(round(seconds * env.fps)), 1)
            u = np.arange(1, n + 1) / n
            phase = min_jerk(u)
            points = pos + phase[:, None] * (target - pos)
            if transport:  # up to carry_z in the first 35%, down in the last 20%, at the carry's ends
                points[:, 2] = np.where(u < 0.5, pos[2] + (carry_z - pos[2]) * min_jerk(u / 0.35),
                                        carry_z + (target[2] - carry_z) * min_jerk((u - 0.8) / 0.2))
            # IK on every IK_STRIDE-th frame and the segment's last; joints in between are
            # interpolated by phase (IK_STRIDE frames of motion apart, so close to the planned path).
            solved = sorted({*range(IK_STRIDE - 1, n, IK_STRIDE), n - 1})
            q_prev, a_prev, arm = q, 0.0, np.empty((n, len(ARM)))
            done = 0
            for k in solved:
                a = phase[k]
                q, err = self.ik.solve(q, points[k], rot_z(yaw_now + a * (key_yaw - yaw_now)), iters=30, tol=2e-5)
                worst = max(worst, err)
                span = a - a_prev
                for j in range(done, k + 1):  # by phase, so the min-jerk timing is kept
                    w = 1.0 if span <= 0 else (phase[j] - a_prev) / span
                    arm[j] = q_prev + w * (q - q_prev)
                q_prev, a_prev, done = q, a, k + 1
            for j in range(n):
                plan.append(np.append(arm[j], grip + phase[j] * (key_grip - grip)))
            pos, yaw_now, grip = target, key_yaw, key_grip
        self._plan = np.asarray(plan, dtype=np.float32)
        self._t = 0
        self.metadata = {"grasp_yaw": round(float(grasp_yaw), 6)}
        if float(c.expert_roll_noise) > 0:  # demos drawn with noise say theirs; without, as before
            self.metadata["roll_offset"] = round(float(roll_offset), 6)
        if approach_offset is not None:
            self.metadata["approach_offset"] = [round(float(v), 6) for v in approach_offset]
        self.ik_error = worst

    def act(self, obs: dict) -> np.ndarray:
        a = self._plan[min(self._t, len(self._plan) - 1)]
        self._t += 1
        return a.copy()
