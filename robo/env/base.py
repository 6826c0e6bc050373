"""Common machinery of the MuJoCo tasks: gymnasium API, control rate, seeding, cameras, features."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from robo.dataset.features import image_key, video_feature
from robo.env.render import CameraRenderer
from robo.errors import RoboError


class MujocoTask(gym.Env):
    """A MuJoCo task driven by absolute joint position targets at `cfg.fps`.

    Subclasses provide `build_xml()`, `_randomize(rng) -> metadata`, `_evaluate() -> (success,
    failure)`, the joint list `joints` (action order) and `state_from_joints(q)`.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"]}
    joints: tuple[str, ...] = ()
    robot_type: str = "sim"
    servo_bus: bool = True  # robot=sim can drive it through a simulated motor bus

    def __init__(self, cfg: Any, fast_visual: bool = True):
        # the schema dataclass, not an OmegaConf node: attribute access on a node costs ~20 us,
        # too much inside a 300 frames/s loop
        from robo.config.validate import plugin_config

        self.cfg = cfg = plugin_config("env", cfg)
        self.fps = int(cfg.fps)
        self.substeps = int(cfg.physics_substeps)
        self.max_steps = int(round(float(cfg.episode_seconds) * self.fps))
        self.cameras = list(cfg.cameras)
        self.image_size = int(cfg.image_size)
        xml = self.build_xml(fast_visual=fast_visual)
        if not fast_visual:  # MuJoCo's defaults, for comparisons: lights cast shadows
            xml = xml.replace(' castshadow="false"', "")
        self.model = mujoco.MjModel.from_xml_string(xml)
        # The control period is an exact number of physics steps: sim time = step / fps.
        self.model.opt.timestep = 1.0 / (self.fps * self.substeps)
        self.data = mujoco.MjData(self.model)
        jids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
        self.qpos_adr = np.array([self.model.jnt_qposadr[j] for j in jids])
        self.qvel_adr = np.array([self.model.jnt_dofadr[j] for j in jids])
        self.joint_ranges = self.model.jnt_range[jids].copy()
        self.ctrl_ranges = self.model.actuator_ctrlrange[: len(self.joints)].copy()
        self.action_space = gym.spaces.Box(
            self.ctrl_ranges[:, 0].astype(np.float32), self.ctrl_ranges[:, 1].astype(np.float32)
        )
        n_state = len(self.state_names())
        spaces = {"observation.state": gym.spaces.Box(-np.inf, np.inf, (n_state,), np.float32)}
        for cam in self.cameras:
            shape = (self.image_size, self.image_size, 3)
            spaces[image_key(cam)] = gym.spaces.Box(0, 255, shape, np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        self._renderer = self._view = None
        if self.cameras:
            try:
                self._renderer = CameraRenderer(self.model, self.cameras, self.image_size, self.image_size)
            except ValueError as e:
                raise RoboError(f"env.cameras={self.cameras}: {e}") from None
        self._per_substep = type(self)._after_substep is not MujocoTask._after_substep
        self._step = 0
        self._episode_metadata: dict = {}
        self._success = False
        self._failure = False

    # --- to implement -------------------------------------------------------------------------
    def build_xml(self, fast_visual: bool = True) -> str:
        raise NotImplementedError

    def _randomize(self, rng: np.random.Generator) -> dict:
        raise NotImplementedError

    def _evaluate(self) -> tuple[bool, bool]:
        """(success, failure) of the current state; failure ends the episode unsuccessfully."""
        raise NotImplementedError

    def _after_substep(self) -> None:
        """Hook run after every physics step (e.g. collision bookkeeping)."""

    def state_from_joints(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, dtype=np.float32)

    def state_names(self) -> list[str]:
        return list(self.joints)

    def realised(self, hand_path: list[list[float]]) -> dict[str, Any] | None:
        """What an episode did of the choices instructions name (e.g. {"expert_side": "left"}), from
        the hand path and the final state; None: this task's instructions ask nothing checkable."""
        return None

    def failure_mode(self) -> str | None:
        """Why the episode just ended without success (e.g. "missed_grasp"), from its final state
        and what the task tracked during it; None: this task does not classify its failures."""
        return None

    def episode_details(self) -> dict[str, Any]:
        """Figures of the episode just run that explain its outcome beyond the failure mode (eval
        writes them to episodes.jsonl); {}: none for this task."""
        return {}

    def instruction_choices(self) -> dict[str, list[str]]:
        """The values each instruction field can take in this task (e.g. {"expert_side": ["left",
        "right"]}): eval's swapped-instruction ablation tells the policy another of them."""
        return {}

    def expert(self):
        raise NotImplementedError

    # --- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        self._step = 0
        self._success = False
        self._failure = False
        self._reset_options = dict(options or {})  # e.g. goal_variant (record.instructions_per_scene)
        meta = self._randomize(self.np_random)
        mujoco.mj_forward(self.model, self.data)
        self._episode_metadata = {"seed": seed, **meta}
        return self._observation(), self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(len(self.joints))
        self.data.ctrl[: len(self.joints)] = np.clip(action, self.ctrl_ranges[:, 0], self.ctrl_ranges[:, 1])
        if self._per_substep:
            for _ in range(self.substeps):
                mujoco.mj_step(self.model, self.data)
                self._after_substep()
        else:  # one call: the GIL is released and re-acquired once per frame, not per substep
            mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        self._step += 1
        success, failure = self._evaluate()
        self._success = self._success or success
        self._failure = self._failure or failure
        terminated = bool(success or failure)
        truncated = bool(not terminated and self._step >= self.max_steps)
        return self._observation(), float(success), terminated, truncated, self._info()

    def render(self):
        """gymnasium's rgb_array render: the top camera (rendered on demand if not configured)."""
        if "top" in self.cameras:
            return self._renderer.render(self.data)["top"]
        if self._view is None:  # its own renderer: observations keep only the configured cameras
            self._view = CameraRenderer(self.model, ["top"], self.image_size, self.image_size)
        return self._view.render(self.data)["top"]

    def close(self):
        for r in (self._renderer, self._view):
            if r is not None:
                r.close()
        self._renderer = self._view = None

    # --- helpers ------------------------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        """Seconds since the reset, from the step count (exact, no float drift)."""
        return self._step / self.fps

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self.qpos_adr].copy()

    def hold_action(self) -> np.ndarray:
        """The action that holds the arm where it is (robot=direct reads it)."""
        return self.joint_positions().astype(np.float32)

    def images(self) -> dict[str, np.ndarray]:
        if self._renderer is None:
            return {}
        return {image_key(k): v for k, v in self._renderer.render(self.data).items()}

    def _observation(self) -> dict[str, np.ndarray]:
        obs = {"observation.state": self.state_from_joints(self.joint_positions())}
        obs.update(self.images())
        return obs

    def _info(self) -> dict:
        return {
            "is_success": self._success,
            "failure": self._failure,
            "step": self._step,
            "time": self.sim_time,
            "episode_metadata": dict(self._episode_metadata),
        }

    @property
    def features(self) -> dict:
        """The LeRobot feature dict of datasets recorded from this task."""
        n = len(self.joints)
        feats = {
            "observation.state": {
                "dtype": "float32", "shape": [len(self.state_names())], "names": self.state_names(),
            },
            "action": {"dtype": "float32", "shape": [n], "names": list(self.joints)},
        }
        for cam in self.cameras:
            feats[image_key(cam)] = video_feature(self.image_size, self.image_size)
        return feats
