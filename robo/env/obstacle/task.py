"""`obstacle`: a planar two-link arm brings its hand past a post in the middle to a goal.

The scripted expert goes left or right of the post at random (50/50, independent of the start),
so the two modes of the demonstrations are mirror images; their mean, in joint space, runs
through the post. Both sides head straight for the post first and branch only
`expert_approach` before it, so until then the observed state does not tell them apart. That is
the point of the task: a policy regressing the mean action meets the branch with both modes
equally likely, averages them and collides; a generative policy picks one.

Layout (top view, metres): base at the origin, start region around (0, 0.08), post at
(0, 0.17), goal around (0, 0.25). The links ride above the post; only the stylus under the
hand reaches down to its height, so the hand is the one part that can touch it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robo.env.base import MujocoTask
from robo.env.render import visual_block
from robo.env.trajectory import along_path, catmull_rom, min_jerk

L1 = 0.14  # upper link, shoulder to elbow
L2 = 0.14  # lower link, elbow to hand
HAND_RADIUS = 0.01

XML = """
<mujoco model="obstacle">
  <compiler angle="radian"/>
  <option integrator="implicitfast"/>
  {visual}
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint armature="0.002" damping="0.01" limited="true" solreflimit="0.004 1"/>
  </default>
  <worldbody>
    <light pos="0 0.15 1" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.45 0.45 0.45" specular="0 0 0"/>
    <geom name="table" type="plane" size="0.4 0.4 0.4" pos="0 0.15 0" rgba="0.82 0.82 0.8 1"/>
    <geom name="goal" type="cylinder" size="{goal_tol} 0.001" pos="0 0.25 0.001" rgba="0.2 0.75 0.3 1"/>
    <geom name="post" type="cylinder" size="{post_r} 0.03" pos="{post_x} {post_y} 0.03"
          rgba="0.85 0.2 0.15 1" contype="1" conaffinity="1"/>
    <geom name="base" type="cylinder" size="0.025 0.04" pos="0 0 0.04" rgba="0.25 0.25 0.3 1"/>
    <camera name="top" pos="0 0.14 0.62" xyaxes="1 0 0 0 1 0" fovy="40"/>
    <body name="upper" pos="0 0 0.075">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-1.2 2.4"/>
      <geom type="capsule" fromto="0 0 0 {l1} 0 0" size="0.012" rgba="0.3 0.45 0.7 1" density="800"/>
      <body name="lower" pos="{l1} 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" range="-0.2 2.9"/>
        <geom type="capsule" fromto="0 0 0 {l2} 0 0" size="0.01" rgba="0.35 0.55 0.8 1" density="800"/>
        <body name="hand" pos="{l2} 0 0">
          <geom name="stylus" type="capsule" fromto="0 0 0 0 0 -0.06" size="{hand_r}"
                rgba="0.95 0.75 0.1 1" contype="1" conaffinity="1" density="400"/>
          <site name="hand" pos="0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="shoulder" joint="shoulder" kp="4" dampratio="1" ctrlrange="-1.2 2.4"/>
    <position name="elbow" joint="elbow" kp="2" dampratio="1" ctrlrange="-0.2 2.9"/>
  </actuator>
</mujoco>
"""


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """Hand (x, y) of joint angles (shoulder, elbow), in metres."""
    q1, q2 = float(q[0]), float(q[1])
    return np.array([L1 * np.cos(q1) + L2 * np.cos(q1 + q2), L1 * np.sin(q1) + L2 * np.sin(q1 + q2)])


def inverse_kinematics(p: np.ndarray) -> np.ndarray:
    """Joint angles putting the hand at (x, y), elbow bent positively (the arm's one branch)."""
    x, y = float(p[0]), float(p[1])
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = float(np.arccos(np.clip(c2, -1.0, 1.0)))
    q1 = float(np.arctan2(y, x) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2)))
    return np.array([q1, q2])


class ObstacleEnv(MujocoTask):
    joints = ("shoulder", "elbow")
    robot_type = "sim_obstacle"

    def build_xml(self, fast_visual: bool = True) -> str:
        c = self.cfg
        return XML.format(
            visual=visual_block(c.image_size, fast_visual), l1=L1, l2=L2, hand_r=HAND_RADIUS,
            post_r=c.obstacle_radius, post_x=c.obstacle_center[0], post_y=c.obstacle_center[1],
            goal_tol=c.goal_tolerance,
        )

    def __init__(self, cfg, fast_visual: bool = True):
        super().__init__(cfg, fast_visual)
        m = self.model
        self._goal_gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "goal")
        self._hand_sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "hand")
        self.goal = np.zeros(2)
        self.collision = False

    def state_names(self) -> list[str]:
        return ["shoulder", "elbow", "hand_x", "hand_y"]

    def state_from_joints(self, q: np.ndarray) -> np.ndarray:
        return np.concatenate([q, forward_kinematics(q)]).astype(np.float32)

    def hand_position(self) -> np.ndarray:
        return self.data.site_xpos[self._hand_sid, :2].copy()

    def _randomize(self, rng: np.random.Generator) -> dict:
        c = self.cfg
        start = np.asarray(c.start_center) + rng.uniform(-1, 1, 2) * np.asarray(c.start_jitter)
        goal = np.asarray(c.goal_center) + rng.uniform(-1, 1, 2) * np.asarray(c.goal_jitter)
        q0 = inverse_kinematics(start)
        self.data.qpos[self.qpos_adr] = q0
        self.data.ctrl[: len(self.joints)] = q0
        self.goal = goal
        self.model.geom_pos[self._goal_gid, :2] = goal
        self.collision = False
        return {
            "start": [round(float(v), 6) for v in start],
            "goal": [round(float(v), 6) for v in goal],
            "obstacle": [float(v) for v in c.obstacle_center],
        }

    def _after_substep(self) -> None:
        # Only the stylus and the post have collision bits, so any contact is the collision.
        if self.data.ncon > 0:
            self.collision = True

    def _evaluate(self) -> tuple[bool, bool]:
        at_goal = np.linalg.norm(self.hand_position() - self.goal) < self.cfg.goal_tolerance
        failure = self.collision and bool(self.cfg.terminate_on_collision)
        return bool(at_goal and not self.collision), failure

    def _info(self) -> dict:
        info = super()._info()
        info["collision"] = bool(getattr(self, "collision", False))
        return info

    def realised(self, hand_path: list[list[float]]) -> dict[str, str]:
        """The side the hand passed the post on ({expert_side}); {} if it never got level with it."""
        path = np.asarray(hand_path, float).reshape(-1, 2)
        post = np.asarray(self.cfg.obstacle_center)
        if len(path) == 0 or path[:, 1].max() < post[1]:
            return {}
        x = path[np.argmin(np.abs(path[:, 1] - post[1])), 0]
        return {"expert_side": "left" if x < post[0] else "right"}  # left: the -x side, as the expert's

    def instruction_choices(self) -> dict[str, list[str]]:
        return {"expert_side": ["left", "right"]}

    def failure_mode(self) -> str:
        return "collision" if self.collision else "timeout"  # touched the post / never reached the goal

    def expert(self) -> ObstacleExpert:
        return ObstacleExpert(self)


class ObstacleExpert:
    """Goes round the post on a side drawn 50/50: straight at it, then round a via point beside it."""

    def __init__(self, env: ObstacleEnv):
        self.env = env
        self.metadata: dict = {}
        self._plan = np.zeros((1, 2))
        self._t = 0

    modes = ("left", "right")

    def reset(self, obs: dict, info: dict, rng: np.random.Generator, mode: str | None = None) -> None:
        """Plan the episode; `mode` forces the side (the recorder balances sides that way)."""
        env, c = self.env, self.env.cfg
        meta = info["episode_metadata"]
        start, goal = np.asarray(meta["start"]), np.asarray(meta["goal"])
        coin = rng.random()  # drawn even when forced, so the rest of the plan is the same
        side = mode if mode is not None else ("left" if coin < 0.5 else "right")
        if side not in self.modes:
            raise ValueError(f"obstacle expert: mode {side!r} is not one of {self.modes}")
        seconds = float(rng.uniform(*c.expert_seconds))
        # Via point beside the post, perpendicular to start→goal. "left" is the -x side: the left
        # hand of someone standing at the base and facing the goal (+y).
        d = goal - start
        along = d / np.linalg.norm(d)
        normal = np.array([along[1], -along[0]])  # points to +x for d along +y
        sign = -1.0 if side == "left" else 1.0
        post = np.asarray(c.obstacle_center)
        via = post + sign * c.expert_clearance * normal
        # Both sides share the path up to the approach point straight before the post, so the
        # observed state does not tell the sides apart until then: the branch is a real choice.
        approach = start + (float((post - start) @ along) - c.expert_approach) * along
        path = catmull_rom(np.stack([start, approach, via, goal]))
        n = max(int(round(seconds * env.fps)), 2)
        path = along_path(path, min_jerk(np.arange(1, n + 1) / n))
        self._plan = np.stack([inverse_kinematics(p) for p in path]).astype(np.float32)
        self._t = 0
        self.metadata = {"expert_side": side, "expert_seconds": round(seconds, 4),
                         "via": [round(float(v), 6) for v in via]}

    def act(self, obs: dict) -> np.ndarray:
        a = self._plan[min(self._t, len(self._plan) - 1)]
        self._t += 1
        return a.copy()
