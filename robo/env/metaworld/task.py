"""`metaworld`: a gymnasium Env over Meta-World v3's own env classes, shaped like MujocoTask.

Each episode runs one metaworld SawyerXYZEnv (one per task, built on first use) unchanged: its
action is Meta-World's (dx, dy, dz, gripper) in [-1, 1], its physics its own (80 steps/s), and
success is its own `info["success"]`; the episode ends on success or after `episode_seconds`.

Seeding (`goals`): `benchmark` picks, from the episode seed, one of the 50 train goals that
metaworld.MT1(task, seed=benchmark_seed) (or MT10(seed=...) when `tasks` are MT10's ten) made,
and sets it with `env.set_task`: the goal set the benchmark defines and reports on. `fresh`
seeds Meta-World's own `seeded_rand_vec` draw from the task's random reset space instead, so
seeds never seen in recording are starts never seen either.

observation.state is the current half of Meta-World's 39-d observation (hand xyz, gripper
opening, two object slots of position + quaternion, zero-padded) and the goal: 21 numbers. The
other 18 (the previous frame, which Meta-World stacks in) are left out; the expert, which reads
the raw 39-d vector, gets it from `raw_observation()`.
"""

from __future__ import annotations

import warnings
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from robo.dataset.features import image_key, video_feature
from robo.env.metaworld import FPS, MAX_PATH, MT10, goal_phrase
from robo.env.render import CameraRenderer
from robo.errors import RoboError

STATE = (["hand_x", "hand_y", "hand_z", "gripper_open"]
         + [f"obj{i}_{c}" for i in (1, 2) for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
         + ["goal_x", "goal_y", "goal_z"])
ACTION = ("dx", "dy", "dz", "gripper")
OPEN = -1.0  # Meta-World's gripper command that opens (its hand resets open)


class MetaWorldEnv(gym.Env):
    """Meta-World task(s) as robo sees a task: cfg, fps, features, expert, episode metadata."""

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"]}
    joints = ACTION
    robot_type = "sawyer"
    servo_bus = False  # commanded in Meta-World's own action space: robot=direct

    def __init__(self, cfg: Any, fast_visual: bool = True):
        from robo.config.validate import plugin_config

        self.cfg = cfg = plugin_config("env", cfg)
        self.fps = int(cfg.fps)
        self.max_steps = int(round(float(cfg.episode_seconds) * self.fps))
        self.cameras = list(cfg.cameras)
        self.image_size = int(cfg.image_size)
        self.tasks = list(cfg.tasks)
        self.fast_visual = fast_visual
        self.action_space = gym.spaces.Box(-1.0, 1.0, (len(ACTION),), np.float32)
        spaces = {"observation.state": gym.spaces.Box(-np.inf, np.inf, (len(STATE),), np.float32)}
        for cam in self.cameras:
            spaces[image_key(cam)] = gym.spaces.Box(0, 255, (self.image_size, self.image_size, 3), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        self._envs: dict[str, Any] = {}  # task -> metaworld env, built on first use
        self._renderers: dict[tuple[str, bool], CameraRenderer] = {}
        self._goal_sets: dict[str, list] = {}
        self._name = self.tasks[0]
        self._raw = np.zeros(39)
        self._gripper = OPEN
        self._step = 0
        self._success = False
        self.last_info: dict = {}  # Meta-World's own info of the last step
        self._episode_metadata: dict = {}
        self._env = self._make(self._name)  # fail here, not mid-record, on a broken install or camera

    # --- Meta-World ---------------------------------------------------------------------------
    def _make(self, name: str):
        if name in self._envs:
            return self._envs[name]
        import metaworld.env_dict as mw

        if self.cfg.goals == "fresh":
            # the goal-observable class: goal in the observation (as MT1/MT10 have it), task set
            env = mw.ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[f"{name}-goal-observable"](seed=0)
        else:
            env = mw.ALL_V3_ENVIRONMENTS[name]()
        step = env.model.opt.timestep * env.frame_skip
        if abs(step * FPS - 1.0) > 1e-9:
            raise RoboError(f"env.tasks: {name} steps every {step * 1000:.2f} ms, not 1/{FPS} s: metaworld "
                            "changed; reinstall it with 'bash scripts/setup.sh metaworld'")
        # Meta-World refuses to step past max_path_length; our own limit is episode_seconds
        env.max_path_length = max(MAX_PATH, self.max_steps)
        if self.fast_visual:  # software rendering: the shadow pass and multisampling dominate
            env.model.vis.quality.shadowsize = 0
            env.model.vis.quality.offsamples = 0
        env.model.vis.global_.offwidth = max(env.model.vis.global_.offwidth, self.image_size)
        env.model.vis.global_.offheight = max(env.model.vis.global_.offheight, self.image_size)
        self._envs[name] = env
        if self.cameras:
            try:
                self._renderers[name, False] = CameraRenderer(env.model, self.cameras, self.image_size,
                                                              self.image_size)
            except ValueError as e:
                raise RoboError(f"env.cameras={self.cameras}: {e}") from None
        return env

    def _goal_set(self, name: str) -> list:
        """The benchmark's train Tasks of `name` (50 goals), built once per process."""
        if name not in self._goal_sets:
            import metaworld

            seed = int(self.cfg.benchmark_seed)
            if len(self.tasks) > 1 and sorted(self.tasks) == sorted(MT10):
                bench = metaworld.MT10(seed=seed)  # MT10's own goals: its RNG runs over all ten tasks
                for t in bench.train_tasks:
                    self._goal_sets.setdefault(t.env_name, []).append(t)
            else:
                self._goal_sets[name] = list(metaworld.MT1(name, seed=seed).train_tasks)
        return self._goal_sets[name]

    def raw_observation(self) -> np.ndarray:
        """Meta-World's own 39-d observation of the current step (what its scripted policies read)."""
        return self._raw.copy()

    @property
    def task_name(self) -> str:
        """The Meta-World task of the current episode."""
        return self._name

    # --- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        name = self.tasks[int(rng.integers(len(self.tasks)))]
        env = self._make(name)
        meta: dict[str, Any] = {"seed": seed, "benchmark_task": name, "goal": goal_phrase(name)}
        if self.cfg.goals == "benchmark":
            goals = self._goal_set(name)
            index = int(rng.integers(len(goals)))
            env.set_task(goals[index])
            meta["goal_index"] = index
        else:
            env._freeze_rand_vec = False
            env.seeded_rand_vec = True
            env.seed(int(rng.integers(2**31 - 1)))
        # a clean MjData (warm starts, contacts): the same seed gives the same start whatever ran before
        mujoco.mj_resetData(env.model, env.data)
        raw, _ = env.reset()
        meta["rand_vec"] = [round(float(v), 6) for v in env._last_rand_vec]
        self._env, self._name, self._raw = env, name, np.asarray(raw, np.float64)
        self._gripper = OPEN
        self._step = 0
        self._success = False
        self.last_info = {}
        self._episode_metadata = meta
        return self._observation(), self._info()

    def step(self, action):
        if not self._episode_metadata:
            raise RoboError("env=metaworld: step() before reset()")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(len(ACTION)), -1.0, 1.0)
        raw, reward, _, _, info = self._env.step(a)
        self._raw = np.asarray(raw, np.float64)
        self._gripper = float(a[3])
        self._step += 1
        self.last_info = info
        success = bool(info["success"])  # Meta-World's own success test
        self._success = self._success or success
        terminated = success
        truncated = bool(not terminated and self._step >= self.max_steps)
        return self._observation(), float(reward), terminated, truncated, self._info()

    def render(self):
        """gymnasium's rgb_array render: the first configured camera, else `corner` (on demand)."""
        if self.cameras:
            return self._renderers[self._name, False].render(self._env.data)[self.cameras[0]]
        key = (self._name, True)
        if key not in self._renderers:
            self._renderers[key] = CameraRenderer(self._env.model, ["corner"], self.image_size, self.image_size)
        return self._renderers[key].render(self._env.data)["corner"]

    def close(self):
        for r in self._renderers.values():
            r.close()
        self._renderers = {}
        for env in self._envs.values():
            env.close()
        self._envs = {}
        self._env = None

    # --- what robo reads ----------------------------------------------------------------------
    def state_names(self) -> list[str]:
        return list(STATE)

    def hold_action(self) -> np.ndarray:
        """Zero deltas with the current gripper command: the hand stays where it is."""
        return np.array([0.0, 0.0, 0.0, self._gripper], dtype=np.float32)

    @property
    def sim_time(self) -> float:
        return self._step / self.fps

    def images(self) -> dict[str, np.ndarray]:
        if not self.cameras:
            return {}
        return {image_key(k): v for k, v in self._renderers[self._name, False].render(self._env.data).items()}

    def _observation(self) -> dict[str, np.ndarray]:
        state = np.concatenate([self._raw[:18], self._raw[36:39]]).astype(np.float32)
        return {"observation.state": state, **self.images()}

    def _info(self) -> dict:
        return {"is_success": self._success, "failure": False, "step": self._step, "time": self.sim_time,
                "episode_metadata": dict(self._episode_metadata)}

    @property
    def features(self) -> dict:
        feats = {
            "observation.state": {"dtype": "float32", "shape": [len(STATE)], "names": list(STATE)},
            "action": {"dtype": "float32", "shape": [len(ACTION)], "names": list(ACTION)},
        }
        for cam in self.cameras:
            feats[image_key(cam)] = video_feature(self.image_size, self.image_size)
        return feats

    def realised(self, hand_path: list[list[float]]) -> dict[str, Any] | None:
        """Several tasks: the goal the episode achieved ({} if none). Each MT10 task is its own
        scene, so only the scene's own goal can be achieved; one task: nothing to check (None)."""
        if len(self.tasks) < 2:
            return None
        return {"goal": goal_phrase(self._name)} if self._success else {}

    def episode_details(self) -> dict[str, Any]:
        """Nothing beyond the failure mode for this task (the robo env interface's hook)."""
        return {}

    def failure_mode(self) -> str | None:
        return None  # Meta-World reports success only

    def instruction_choices(self) -> dict[str, list[str]]:
        return {"goal": [goal_phrase(t) for t in self.tasks]} if len(self.tasks) > 1 else {}

    def expert(self) -> MetaWorldExpert:
        return MetaWorldExpert(self)


class MetaWorldExpert:
    """metaworld.policies' scripted policy of the episode's task, on the raw 39-d observation."""

    def __init__(self, env: MetaWorldEnv):
        self.env = env
        self.metadata: dict = {}
        self._policy = None

    def reset(self, obs: dict, info: dict, rng: np.random.Generator | None = None,
              mode: str | None = None) -> None:
        from metaworld.policies import ENV_POLICY_MAP

        name = info["episode_metadata"]["benchmark_task"]
        self._policy = ENV_POLICY_MAP[name]()
        self.metadata = {"expert": type(self._policy).__name__}

    def act(self, obs: dict) -> np.ndarray:
        with warnings.catch_warnings():  # its gains often ask for more than [-1, 1]; we clip, as Meta-World does
            warnings.simplefilter("ignore", UserWarning)
            a = self._policy.get_action(self.env.raw_observation())
        return np.clip(a, -1.0, 1.0).astype(np.float32)
