"""Damped-least-squares inverse kinematics on MuJoCo's site Jacobian (position + orientation)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

_Y = [1, 2, 0]  # index permutations of a cross product
_Z = [2, 0, 1]


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class SiteIK:
    """Solves joint positions placing a site at a pose, on a private MjData (the sim is untouched)."""

    def __init__(self, model: mujoco.MjModel, site: str, joints: list[str], rot_weight: float = 0.3,
                 damping: float = 1e-3):
        self.model = model
        self.data = mujoco.MjData(model)
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self.dofs = np.array([model.jnt_dofadr[j] for j in jids])
        self.lo, self.hi = model.jnt_range[jids, 0], model.jnt_range[jids, 1]
        self.rot_weight = rot_weight
        self.damping = damping
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._reg = damping**2 * np.eye(len(self.dofs))

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site position and rotation matrix at joint positions q."""
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def solve(self, q0: np.ndarray, pos: np.ndarray, rot: np.ndarray, iters: int = 60,
              tol: float = 1e-6) -> tuple[np.ndarray, float]:
        """Joint positions from start q0 reaching (pos, rot); returns (q, residual norm)."""
        # Written for speed: the expert solves this ~50 times per episode inside recording.
        q = np.minimum(np.maximum(np.asarray(q0, dtype=float), self.lo), self.hi)
        m, d, w, sid = self.model, self.data, self.rot_weight, self.site
        e = np.empty(6)
        jac = np.empty((6, len(self.dofs)))
        rot_t = np.asarray(rot).T
        contiguous = np.all(np.diff(self.qadr) == 1)
        qslice = slice(int(self.qadr[0]), int(self.qadr[-1]) + 1)
        err = np.inf
        for _ in range(iters):
            if contiguous:
                d.qpos[qslice] = q
            else:
                d.qpos[self.qadr] = q
            mujoco.mj_kinematics(m, d)
            a = d.site_xmat[sid].reshape(3, 3).T
            e[:3] = pos - d.site_xpos[sid]
            # 0.5 * sum_i r_i x rot_i over the frame axes (np.cross is slow on tiny arrays)
            e[3:] = (0.5 * w) * (a[:, _Y] * rot_t[:, _Z] - a[:, _Z] * rot_t[:, _Y]).sum(axis=0)
            err = math.sqrt(float(e @ e))
            if err < tol:
                break
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, sid)
            jac[:3] = self._jacp[:, self.dofs]
            jac[3:] = w * self._jacr[:, self.dofs]
            jt = jac.T
            dq = np.linalg.solve(jt @ jac + self._reg, jt @ e)  # damped least squares
            q = np.minimum(np.maximum(q + dq, self.lo), self.hi)
        return q, err
