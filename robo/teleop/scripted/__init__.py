"""scripted: the task's own expert, random per episode (seeded from record.seed)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robo.teleop.config import TeleopConfig


@dataclass
class ScriptedConfig(TeleopConfig):
    def build(self, env, seed):
        return ScriptedTeleop(self, env, seed)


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


CONFIG = ScriptedConfig
