"""Teleoperation sources for recording: the task's scripted expert, or replayed dataset actions."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robo.errors import RoboError


class ScriptedTeleop:
    """The task's expert; takes are random (seeded), so a failed one is worth re-recording.

    An expert with several modes (obstacle: left/right) gets them in permuted blocks: each
    run of len(modes) episodes holds every mode once, in a random order. Each episode is still
    50/50 and independent of its start, and a dataset's split cannot drift outside 40-60%.
    """

    name = "scripted"
    deterministic = False

    def __init__(self, cfg, env, seed: int = 0):
        self.env = env
        self.expert = env.expert()
        self.seed = int(seed)
        self.metadata: dict = {}
        self.done = False

    def episode_seed(self, index: int, default: int) -> int:
        return default

    def mode(self, episode: int) -> str | None:
        modes = tuple(getattr(self.expert, "modes", ()))
        if len(modes) < 2:
            return None
        block, pos = divmod(int(episode), len(modes))
        order = np.random.default_rng([self.seed, block, 2]).permutation(len(modes))
        return modes[int(order[pos])]

    def reset(self, obs: dict, info: dict, rng: np.random.Generator, index: int, episode: int) -> None:
        self.expert.reset(obs, info, rng, mode=self.mode(episode))
        self.metadata = dict(self.expert.metadata)
        self.done = False

    def act(self, obs: dict) -> np.ndarray:
        return self.expert.act(obs)


class ReplayTeleop:
    """Sends the recorded actions of an existing dataset, episode by episode, from the same seed.

    The sim is deterministic, so a replay of a dataset recorded here reproduces its episodes.
    """

    name = "replay"
    deterministic = True

    def __init__(self, cfg, env):
        from robo.dataset.reader import DatasetMeta, load_columns

        self.root = Path(str(cfg.dataset))
        meta = DatasetMeta(self.root)
        if meta.total_episodes == 0:
            raise RoboError(f"teleop.dataset={self.root}: has no episodes to replay")
        src = meta.features.get("action", {})
        if list(src.get("shape", [])) != [len(env.joints)]:
            raise RoboError(f"teleop.dataset={self.root}: action shape {src.get('shape')} does not fit "
                            f"this task's {len(env.joints)} joints; pick the env it was recorded with")
        cols = load_columns(meta, ["action", "episode_index"])
        self.meta = meta
        self.actions = {int(e): cols["action"][cols["episode_index"] == e]
                        for e in range(meta.total_episodes)}
        chosen = list(cfg.episodes) if cfg.episodes is not None else list(range(meta.total_episodes))
        bad = [e for e in chosen if e not in self.actions]
        if bad or not chosen:
            raise RoboError(f"teleop.episodes={chosen}: the dataset has episodes 0..{meta.total_episodes - 1}")
        self.sources = chosen
        self.metadata: dict = {}
        self.done = False
        self._plan = np.zeros((0, len(env.joints)))
        self._t = 0

    def source(self, index: int) -> int:
        return self.sources[index % len(self.sources)]

    def episode_seed(self, index: int, default: int) -> int:
        seed = self.meta.episode_metadata(self.source(index)).get("seed")
        return int(seed) if seed is not None else default

    def reset(self, obs: dict, info: dict, rng: np.random.Generator, index: int, episode: int) -> None:
        src = self.source(index)
        self._plan = self.actions[src]
        self._t = 0
        self.done = False
        kept = {k: v for k, v in self.meta.episode_metadata(src).items() if k not in info["episode_metadata"]}
        self.metadata = {**kept, "replay_of": {"dataset": str(self.root), "episode": src}}

    def act(self, obs: dict) -> np.ndarray:
        a = self._plan[min(self._t, len(self._plan) - 1)]
        self._t += 1
        self.done = self._t >= len(self._plan)
        return np.asarray(a, dtype=np.float32)


def make_teleop(cfg, env, seed: int = 0):
    if cfg.name == "scripted":
        return ScriptedTeleop(cfg, env, seed)
    if cfg.name == "replay":
        return ReplayTeleop(cfg, env)
    raise RoboError(f"teleop={cfg.name}: unknown (valid: replay, scripted)")
