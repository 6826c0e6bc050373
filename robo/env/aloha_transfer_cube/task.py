"""ALOHA transfer-cube through gym-aloha's own dm_control task: its MJCF, START_ARM_POSE, cube
sampling (`sample_box_pose(seed)`), gripper normalisation and reward (4 = the left gripper holds
the cube off the table: the benchmark's success). robo renders the cameras itself, at the
configured size with cheap visual settings: gym-aloha's task renders three 480 x 640 views with
shadows and 4x multisampling every step, about 2 steps/s in software rendering here.
"""

from __future__ import annotations

import collections
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from gym_aloha import constants as C
from gym_aloha.tasks import sim
from gym_aloha.utils import sample_box_pose

from robo.dataset.features import image_key, video_feature
from robo.env.render import CameraRenderer
from robo.errors import RoboError

# What the highest reward an episode reached says about a failure (gym-aloha's reward stages).
FAILURE_MODES = {0: "missed_grasp", 1: "not_lifted", 2: "no_handover", 3: "handover_on_table"}


class _JointTask(sim.TransferCubeTask):
    """gym-aloha's joint-control task; observations without its renders (robo renders)."""

    def get_observation(self, physics):
        return collections.OrderedDict(qpos=self.get_qpos(physics), qvel=self.get_qvel(physics),
                                       env_state=self.get_env_state(physics))


def _environment(xml: str, task) -> control.Environment:
    physics = dm_mujoco.Physics.from_xml_path(str(C.ASSETS_DIR / xml))
    return control.Environment(physics, task, float("inf"), control_timestep=C.DT, n_sub_steps=None,
                               flat_observation=False)


class AlohaTransferCubeEnv(gym.Env):
    """Two ViperX arms; the right one picks the cube and hands it to the left one.

    Actions and `observation.state` are gym-aloha's 14 values: per arm 6 joint positions (rad)
    and the gripper normalised to 0 (closed) .. 1 (open), left arm first.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"]}
    joints: tuple[str, ...] = tuple(C.JOINTS)
    robot_type = "aloha"
    servo_bus = False  # robot=direct: the benchmark's own joint-position actuators

    def __init__(self, cfg: Any, fast_visual: bool = True):
        from robo.config.validate import plugin_config

        self.cfg = cfg = plugin_config("env", cfg)
        self.fps = int(cfg.fps)
        self.max_steps = int(round(float(cfg.episode_seconds) * self.fps))
        self.cameras = list(cfg.cameras)
        self.height, self.width = int(cfg.image_size), int(cfg.image_width)
        self._task = _JointTask()
        self._env = _environment("bimanual_viperx_transfer_cube.xml", self._task)
        self.physics = self._env.physics
        self.model, self.data = self.physics.model.ptr, self.physics.data.ptr
        steps = round(C.DT / self.model.opt.timestep)
        if steps != int(cfg.physics_substeps):  # a gym-aloha whose MJCF changed its timestep
            raise RoboError(f"env.physics_substeps={cfg.physics_substeps}: gym-aloha's model steps {steps} "
                            "times per control step")
        arm = [i for i in range(len(self.joints)) if i not in (6, 13)]
        names = [f"vx300s_{side}/{j}" for side in ("left", "right")
                 for j in ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")]
        low, high = np.zeros(14, np.float32), np.ones(14, np.float32)
        for i, name in zip(arm, names, strict=True):
            low[i], high[i] = self.model.jnt_range[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)]
        self.action_space = gym.spaces.Box(low, high)
        spaces = {"observation.state": gym.spaces.Box(-np.inf, np.inf, (14,), np.float32)}
        for cam in self.cameras:
            spaces[image_key(cam)] = gym.spaces.Box(0, 255, (self.height, self.width, 3), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        if fast_visual:  # see robo/env/render.py: shadows and multisampling dominate software rendering
            q = self.model.vis.quality
            q.shadowsize, q.offsamples, q.numslices, q.numstacks = 0, 0, 8, 2
        self.model.vis.global_.offwidth = max(self.width, 1)
        self.model.vis.global_.offheight = max(self.height, 1)
        self._renderer = self._view = None
        if self.cameras:
            try:
                self._renderer = CameraRenderer(self.model, self.cameras, self.height, self.width)
            except ValueError as e:
                raise RoboError(f"env.cameras={self.cameras}: {e}") from None
        self._step = 0
        self._best = 0.0
        self._success = False
        self._qpos = np.zeros(14)
        self._episode_metadata: dict = {}

    # --- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # The benchmark's own sampling: a seed gives the same cube as gym-aloha's env on that seed.
        pose = sample_box_pose(seed)
        sim.BOX_POSE[0] = pose  # read by gym-aloha's initialize_episode
        ts = self._env.reset()
        self._step, self._best, self._success = 0, 0.0, False
        self._qpos = ts.observation["qpos"]
        self._episode_metadata = {"seed": seed, "cube_x": float(pose[0]), "cube_y": float(pose[1])}
        return self._observation(), self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(14)
        ts = self._env.step(action)
        self._step += 1
        reward = float(ts.reward or 0.0)
        self._best = max(self._best, reward)
        success = reward == self._task.max_reward
        self._success = self._success or success
        self._qpos = ts.observation["qpos"]
        truncated = bool(not success and self._step >= self.max_steps)
        return self._observation(), reward, bool(success), truncated, self._info()

    def render(self):
        if "top" in self.cameras:
            return self._renderer.render(self.data)["top"]
        if self._view is None:
            self._view = CameraRenderer(self.model, ["top"], self.height, self.width)
        return self._view.render(self.data)["top"]

    def close(self):
        for r in (self._renderer, self._view):
            if r is not None:
                r.close()
        self._renderer = self._view = None

    # --- what robo asks of a task -------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        return self._step / self.fps

    def state_names(self) -> list[str]:
        return list(self.joints)

    def state_from_joints(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, dtype=np.float32)

    def joint_positions(self) -> np.ndarray:
        return np.asarray(self._qpos, dtype=np.float64).copy()

    def hold_action(self) -> np.ndarray:
        return self.joint_positions().astype(np.float32)

    def images(self) -> dict[str, np.ndarray]:
        if self._renderer is None:
            return {}
        return {image_key(k): v for k, v in self._renderer.render(self.data).items()}

    def _observation(self) -> dict[str, np.ndarray]:
        return {"observation.state": self.state_from_joints(self._qpos), **self.images()}

    def _info(self) -> dict:
        return {"is_success": self._success, "failure": False, "step": self._step, "time": self.sim_time,
                "reward": self._best, "episode_metadata": dict(self._episode_metadata)}

    @property
    def features(self) -> dict:
        feats = {
            "observation.state": {"dtype": "float32", "shape": [14], "names": list(self.joints)},
            "action": {"dtype": "float32", "shape": [14], "names": list(self.joints)},
        }
        for cam in self.cameras:
            feats[image_key(cam)] = video_feature(self.height, self.width)
        return feats

    def episode_details(self) -> dict[str, Any]:
        """Nothing beyond the failure mode for this task (the robo env interface's hook)."""
        return {}

    def failure_mode(self) -> str | None:
        return None if self._success else FAILURE_MODES.get(int(self._best), "missed_grasp")

    def realised(self, hand_path: list[list[float]]) -> dict[str, Any] | None:
        return None

    def instruction_choices(self) -> dict[str, list[str]]:
        return {}

    def expert(self):
        from robo.env.aloha_transfer_cube.expert import TransferCubeExpert

        return TransferCubeExpert(self)
