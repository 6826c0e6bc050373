"""bc: an MLP regresses a chunk of actions with MSE (the baseline the generative policies beat).

Trained with squared error it predicts the conditional mean, so when demonstrations go left or
right around an obstacle it averages the two modes and drives into the obstacle.
"""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import param
from robo.policy.config import PolicyConfig


@dataclass
class BCConfig(PolicyConfig):
    hidden_dims: list[int] = param("MLP hidden layer widths")
    dropout: float = param("dropout after each hidden layer", min=0.0)

    def build(self, features, stats, *, load_pretrained: bool = True):
        from robo.policy.bc.model import BCPolicy

        return BCPolicy(self, features, stats, load_pretrained=load_pretrained)


CONFIG = BCConfig
