"""act: Action Chunking with Transformers (Zhao et al.), a conditional VAE over action chunks.

Training: a transformer encoder reads [CLS, state, action chunk] and gives the posterior over a
latent style variable z; the decoder predicts the chunk from z, the state and the camera
feature-map tokens; loss = L1 + kl_weight * KL. Inference: z = 0 (the prior mean). Optional
temporal ensembling (`temporal_ensemble_coeff`, e.g. 0.01) predicts every step and averages
the overlapping chunks with weights exp(-coeff * i), the oldest prediction weighted most.
"""

from __future__ import annotations

import math
from collections import deque

import torch
from torch import nn

from robo.policy.base import Policy


def sine_table(n: int, dim: int) -> torch.Tensor:
    pos = torch.arange(n, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    table = torch.zeros(n, dim)
    table[:, 0::2] = torch.sin(pos * div)
    table[:, 1::2] = torch.cos(pos * div)[:, : dim // 2]
    return table


def sine_2d(h: int, w: int, dim: int) -> torch.Tensor:
    """(h*w, dim) positional embedding: half the channels encode the row, half the column."""
    half = dim // 2
    rows = sine_table(h, half)[:, None, :].expand(h, w, half)
    cols = sine_table(w, dim - half)[None, :, :].expand(h, w, dim - half)
    return torch.cat([rows, cols], -1).reshape(h * w, dim)


def _encoder(cfg, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(cfg.dim_model, cfg.n_heads, cfg.dim_feedforward, cfg.dropout,
                                       activation="relu", batch_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class ACTPolicy(Policy):
    name = "act"

    def __init__(self, config, features, stats, *, load_pretrained: bool = True):
        super().__init__(config, features, stats, load_pretrained=load_pretrained)
        d, h = config.dim_model, config.horizon
        # posterior encoder over [CLS, state, actions] (training only)
        self.vae_cls = nn.Parameter(torch.zeros(1, 1, d))
        self.vae_state = nn.Linear(self.state_dim, d) if self.state_dim else None
        self.vae_action = nn.Linear(self.action_dim, d)
        self.register_buffer("vae_pos", sine_table(2 + h, d)[None], persistent=False)
        self.vae_encoder = _encoder(config, config.n_vae_encoder_layers) if config.use_vae else None
        self.vae_out = nn.Linear(d, 2 * config.latent_dim)
        # decoder side: tokens [z, state, camera features...]
        self.latent_in = nn.Linear(config.latent_dim, d)
        self.state_in = nn.Linear(self.state_dim, d) if self.state_dim else None
        self.token_pos = nn.Parameter(torch.zeros(1, 2, d))
        if self.image_encoder is not None:
            c, fh, fw = self.image_encoder.map_shape
            self.image_in = nn.Conv2d(c, d, 1)
            self.register_buffer("image_pos", sine_2d(fh, fw, d)[None], persistent=False)
        self.encoder = _encoder(config, config.n_encoder_layers)
        dec_layer = nn.TransformerDecoderLayer(d, config.n_heads, config.dim_feedforward, config.dropout,
                                               activation="relu", batch_first=True)
        self.decoder = nn.TransformerDecoder(dec_layer, config.n_decoder_layers)
        self.queries = nn.Parameter(torch.randn(1, h, d) * 0.02)
        self.action_head = nn.Linear(d, self.action_dim)
        nn.init.normal_(self.token_pos, std=0.02)
        # which camera a feature-map cell comes from: the cells of every camera share image_pos
        self.camera_embed = nn.Parameter(torch.zeros(len(self.image_keys), 1, d))
        nn.init.normal_(self.camera_embed, std=0.02)
        self._chunks: deque = deque(maxlen=h)

    def _state(self, nobs) -> torch.Tensor | None:
        if not self.state_keys:
            return None
        return torch.cat([nobs[k][:, -1].flatten(1) for k in self.state_keys], -1)

    def _posterior(self, state, action, mask) -> tuple[torch.Tensor, torch.Tensor]:
        b = action.shape[0]
        tokens = [self.vae_cls.expand(b, -1, -1)]
        if state is not None:
            tokens.append(self.vae_state(state)[:, None])
        tokens.append(self.vae_action(action))
        x = torch.cat(tokens, 1)
        x = x + self.vae_pos[:, : x.shape[1]]
        keep = torch.ones(b, x.shape[1] - action.shape[1], dtype=torch.bool, device=x.device)
        pad = ~torch.cat([keep, mask.bool()], 1)  # padded actions are not attended to
        out = self.vae_encoder(x, src_key_padding_mask=pad)[:, 0]
        mu, logvar = self.vae_out(out).chunk(2, -1)
        return mu, logvar

    def _decode(self, nobs, z: torch.Tensor) -> torch.Tensor:
        b = z.shape[0]
        state = self._state(nobs)
        tokens = [self.latent_in(z)[:, None] + self.token_pos[:, :1]]
        if state is not None:
            tokens.append(self.state_in(state)[:, None] + self.token_pos[:, 1:2])
        for i, key in enumerate(self.image_keys):
            fmap = self.image_in(self.image_encoder.feature_map(nobs[key][:, -1]))
            tokens.append(fmap.flatten(2).transpose(1, 2) + self.image_pos + self.camera_embed[i])
        memory = self.encoder(torch.cat(tokens, 1))
        out = self.decoder(self.queries.expand(b, -1, -1), memory)
        return self.action_head(out)

    def loss(self, nobs, action, mask, batch):
        b = action.shape[0]
        logs = {}
        if self.config.use_vae:
            mu, logvar = self._posterior(self._state(nobs), action, mask)
            z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
            kl = (-0.5 * (1 + logvar - mu**2 - logvar.exp())).sum(-1).mean()
        else:
            z = torch.zeros(b, self.config.latent_dim, device=action.device)
            kl = torch.zeros((), device=action.device)
        l1 = self.masked_mean((self._decode(nobs, z) - action).abs(), mask)
        loss = l1 + self.config.kl_weight * kl
        logs.update(l1=l1.detach(), kl=kl.detach())
        return loss, logs

    def predict_normalized(self, nobs, batch, generator):
        b = next(iter(nobs.values())).shape[0]
        z = torch.zeros(b, self.config.latent_dim, device=self.device)  # the prior's mean
        return self._decode(nobs, z)

    def reset(self) -> None:
        super().reset()
        self._chunks.clear()

    def select_action(self, obs, generator=None):
        if self.config.temporal_ensemble_coeff is None:
            return super().select_action(obs, generator)
        window = self._push_obs(obs)
        self._chunks.append(self.predict_action_chunk(window, generator))
        # chunk predicted i steps ago proposes its i-th action; oldest first gets weight exp(0)
        ages = range(len(self._chunks) - 1, -1, -1)
        proposals = [chunk[:, age] for age, chunk in zip(ages, self._chunks, strict=True)]
        weights = torch.exp(-self.config.temporal_ensemble_coeff * torch.arange(len(proposals), dtype=torch.float32))
        weights = (weights / weights.sum()).to(proposals[0].device)
        return sum(w * p for w, p in zip(weights, proposals, strict=False))
