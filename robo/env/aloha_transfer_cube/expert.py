"""robo's scripted transfer-cube expert: keyframes of each gripper's tool point (between its
fingertips), solved to joint targets by inverse kinematics every control step (gym-aloha ships
the scene, not a policy).

The right gripper comes down on the cube pitched 60°, closes, carries the cube to a meeting
point above the middle of the table and opens once the left gripper, rolled 90° to face it, has
closed on the cube from the other side. The ACT paper made its scripted data the same way from
mocap-welded end effectors; on MuJoCo 3.8.1 gym-aloha's welds lag their targets by 3-13 cm
(measured), so robo solves the joints itself (robo.env.ik) and the joint actuators track them.
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
from gym_aloha import constants as C

from robo.env.ik import SiteIK

SIDES = ("left", "right")  # the action's halves, in this order
ARM = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
# The tool point in the gripper link's frame: where gym-aloha's end-effector scene welds its
# mocap bodies (eq_data at qpos0), 13.5 cm out along the fingers; the right arm's frame is turned
# half a turn about z, so both tool frames start level and facing along the world's x.
TOOL = {"left": ([0.1347, 0.0, -0.002], [1.0, 0.0, 0.0, 0.0]),
        "right": ([0.1347, 0.0, -0.002], [0.0, 0.0, 0.0, 1.0])}
MEET = np.array([0.0, 0.5, 0.25])  # above the table's centre, between the arms (m, world frame)
OPEN, CLOSED = 1.0, 0.0  # gym-aloha's normalised gripper positions


def _quat(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, dtype=np.float64), np.deg2rad(degrees))
    return q


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    return q


def keyframes(cube: np.ndarray, start: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, list[dict]]:
    """Each tool point's keyframes: time step `t`, position `xyz`, orientation `quat` and
    normalised gripper `g`; a keyframe without xyz or quat keeps the previous one's, the first is
    the start pose. Orientations turn each tool from its start pose, about its own axes."""
    pick = _mul(start["right"][1], _quat((0, 1, 0), -60))
    face = _mul(start["left"][1], _quat((1, 0, 0), 90))
    above, at = cube + np.array([0, 0, 0.08]), cube + np.array([0, 0, -0.015])
    right = [
        {"t": 0, "g": CLOSED},
        {"t": 90, "xyz": above, "quat": pick, "g": OPEN},  # over the cube, open
        {"t": 130, "xyz": at, "g": OPEN},  # down around it
        {"t": 170, "xyz": at, "g": CLOSED},  # grasp
        {"t": 200, "xyz": MEET + np.array([0.05, 0, 0]), "g": CLOSED},  # lift towards the middle
        {"t": 220, "xyz": MEET, "g": CLOSED},  # hold it at the meeting point
        {"t": 310, "xyz": MEET, "g": OPEN},  # let go once the left gripper holds it
        {"t": 360, "xyz": MEET + np.array([0.1, 0, 0]), "g": OPEN},  # back off to the right
        {"t": 400, "xyz": MEET + np.array([0.1, 0, 0]), "g": OPEN},
    ]
    left = [
        {"t": 0, "g": CLOSED},
        {"t": 100, "xyz": MEET + np.array([-0.1, 0, -0.02]), "quat": face, "g": OPEN},  # wait beside the meeting point
        {"t": 260, "xyz": MEET + np.array([0.02, 0, -0.02]), "g": OPEN},  # around the cube
        {"t": 310, "xyz": MEET + np.array([0.02, 0, -0.02]), "g": CLOSED},  # grasp
        {"t": 360, "xyz": MEET + np.array([-0.1, 0, -0.02]), "g": CLOSED},  # take it to the left
        {"t": 400, "xyz": MEET + np.array([-0.1, 0, -0.02]), "g": CLOSED},
    ]
    return {"right": right, "left": left}


def interpolate(keys: list[dict], t: int, start_xyz: np.ndarray, start_quat: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, float]:
    """Pose and gripper at step t, linear between keyframes (quaternions normalised)."""
    filled, xyz, quat = [], np.asarray(start_xyz, dtype=np.float64), np.asarray(start_quat, dtype=np.float64)
    for k in keys:
        xyz = np.asarray(k.get("xyz", xyz), dtype=np.float64)
        quat = np.asarray(k.get("quat", quat), dtype=np.float64)
        filled.append((k["t"], xyz, quat, float(k["g"])))
    if t >= filled[-1][0]:
        return filled[-1][1], filled[-1][2], filled[-1][3]
    for (t0, p0, q0, g0), (t1, p1, q1, g1) in itertools.pairwise(filled):
        if t0 <= t < t1:
            u = (t - t0) / (t1 - t0)
            q = (1 - u) * q0 + u * (q1 if np.dot(q0, q1) >= 0 else -q1)
            return p0 + u * (p1 - p0), q / np.linalg.norm(q), g0 + u * (g1 - g0)
    return filled[0][1], filled[0][2], filled[0][3]


def tool_model() -> mujoco.MjModel:
    """gym-aloha's joint-control scene with a site at each tool point (for the IK only)."""
    spec = mujoco.MjSpec.from_file(str(C.ASSETS_DIR / "bimanual_viperx_transfer_cube.xml"))
    for side, (pos, quat) in TOOL.items():
        spec.body(f"vx300s_{side}/gripper_link").add_site(name=f"robo_tool_{side}", pos=pos, quat=quat)
    return spec.compile()


class TransferCubeExpert:
    """Plans the episode's 14 joint targets per step at its first action, then plays them."""

    modes: tuple[str, ...] = ()

    def __init__(self, env):
        self.env = env
        if getattr(env, "_tool_model", None) is None:  # compiled once per env: eval asks an expert per episode
            env._tool_model = tool_model()
        self.ik = {side: SiteIK(env._tool_model, f"robo_tool_{side}", [f"vx300s_{side}/{j}" for j in ARM],
                                rot_weight=0.5) for side in SIDES}
        self.metadata: dict = {}
        self.ik_error = 0.0
        self._cube = np.zeros(3)
        self._plan: np.ndarray | None = None
        self._t = 0

    def reset(self, obs: dict, info: dict, rng: np.random.Generator | None = None, mode: str | None = None) -> None:
        meta = info["episode_metadata"]
        noise = float(self.env.cfg.expert_noise)
        offset = np.zeros(3)
        if noise > 0 and rng is not None:
            offset[:2] = rng.normal(0.0, noise, 2)
        self._cube = np.array([meta["cube_x"], meta["cube_y"], 0.05]) + offset  # gym-aloha drops it from 5 cm
        self._plan = None  # planned at the first act: eval's instruction lookup only needs the metadata
        self._t = 0
        self.metadata = {"grasp_offset": [round(float(v), 5) for v in offset[:2]]}

    def _solve(self) -> np.ndarray:
        home = np.asarray(C.START_ARM_POSE, dtype=np.float64)
        q = {"left": home[0:6].copy(), "right": home[8:14].copy()}
        start = {}
        for side in SIDES:
            pos, mat = self.ik[side].forward(q[side])
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, mat.reshape(9))
            start[side] = (pos, quat)
        keys = keyframes(self._cube, start)
        plan, worst = [], 0.0
        for t in range(1, self.env.max_steps + 1):
            row = []
            for side in SIDES:
                pos, quat, grip = interpolate(keys[side], t, *start[side])
                mat = np.zeros(9)
                mujoco.mju_quat2Mat(mat, quat)
                q[side], err = self.ik[side].solve(q[side], pos, mat.reshape(3, 3), iters=30, tol=1e-5)
                worst = max(worst, err)
                row += [*q[side], grip]
            plan.append(row)
        self.ik_error = worst
        return np.asarray(plan, dtype=np.float32)

    def act(self, obs: dict) -> np.ndarray:
        if self._plan is None:
            self._plan = self._solve()
        a = self._plan[min(self._t, len(self._plan) - 1)]
        self._t += 1
        return a.copy()
