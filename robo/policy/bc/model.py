"""bc: explicit regression of an action chunk with MSE.

An MLP maps the observation window to `horizon` actions. Trained with squared error it predicts
the conditional mean, so when demonstrations go left or right around an obstacle it averages the
two modes (and drives into the obstacle): the baseline the generative policies are compared to.
"""

from __future__ import annotations

import torch
from torch import nn

from robo.policy.base import Policy


class BCPolicy(Policy):
    name = "bc"

    def __init__(self, config, features, stats, *, load_pretrained: bool = True):
        super().__init__(config, features, stats, load_pretrained=load_pretrained)
        layers: list[nn.Module] = []
        width = config.n_obs_steps * self.obs_feature_dim
        for hidden in config.hidden_dims:
            layers += [nn.Linear(width, hidden), nn.GELU()]
            if config.dropout > 0:
                layers.append(nn.Dropout(config.dropout))
            width = hidden
        layers.append(nn.Linear(width, config.horizon * self.action_dim))
        self.mlp = nn.Sequential(*layers)

    def _forward(self, nobs) -> torch.Tensor:
        feats = self.encode_obs(nobs).flatten(1)
        return self.mlp(feats).reshape(-1, self.config.horizon, self.action_dim)

    def loss(self, nobs, action, mask, batch):
        loss = self.masked_mean((self._forward(nobs) - action) ** 2, mask)
        return loss, {"mse": loss.detach()}

    def predict_normalized(self, nobs, batch, generator):
        return self._forward(nobs)
