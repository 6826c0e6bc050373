"""replay: the recorded actions of an existing dataset, each episode from its recorded seed."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from robo.config.schema import param
from robo.errors import RoboError
from robo.teleop.config import TeleopConfig


@dataclass
class ReplayConfig(TeleopConfig):
    dataset: str = param("dataset whose actions are replayed (record into another paths.raw_dataset)")
    episodes: Optional[list[int]] = param("source episodes to replay, cycled; null: all, in order")

    def build(self, env, seed):
        return ReplayTeleop(self, env)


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


CONFIG = ReplayConfig
