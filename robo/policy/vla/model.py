"""vla: prefix = [state token, (entity tokens,) 4x4 cells per camera, instruction tokens] through a small
transformer; the action expert is a flow-matching transformer over the chunk's action tokens.

Flow convention as `flow`: tau = 0 is noise, tau = 1 the chunk; x_tau = tau a + (1 - tau) eps,
the expert predicts the velocity a - eps; training times tau = time_max (1 - Beta(1.5, 1)) weight
the noisy end; inference integrates num_inference_steps Euler steps. The prefix is computed once
per chunk and reused by every step (it does not depend on tau); inference runs the expert through
`fast.ExpertCache`, which also caches each layer's cross-attention keys and values of the prefix.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from robo.dataset.features import ENV_STATE
from robo.errors import RoboError
from robo.policy.base import Policy
from robo.policy.language import LanguageEncoder
from robo.policy.rtc import soft_mask


def time_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """(B,) times in [0, 1] -> (B, dim) sinusoidal features."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / max(1, half - 1))
    angles = 1000.0 * t[:, None] * freqs[None]
    return torch.cat([angles.sin(), angles.cos()], -1)


class VLAPolicy(Policy):
    name = "vla"

    def __init__(self, config, features, stats, *, load_pretrained: bool = True):
        super().__init__(config, features, stats, load_pretrained=load_pretrained)
        d = config.dim_model
        self.backbone = None
        if config.backbone.path is not None:  # a local Hugging Face VLM reads cameras, instruction and state
            from robo.policy.vla.backbone import HFBackbone

            self.image_encoder = None  # the VLM's own vision encoder reads the cameras
            self.backbone = HFBackbone(config.backbone, self.state_dim, len(self.image_keys), config.max_tokens, d,
                                       load_pretrained=load_pretrained)
        else:
            self._build_prefix(config, d)
        self.action_in = nn.Linear(self.action_dim, d)
        self.time_in = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.action_pos = nn.Parameter(torch.randn(1, config.horizon, d) * 0.02)
        expert = nn.TransformerDecoderLayer(d, config.n_heads, config.dim_feedforward, config.dropout,
                                            activation="gelu", batch_first=True, norm_first=True)
        self.expert = nn.TransformerDecoder(expert, config.n_expert_layers)
        self.expert_norm = nn.LayerNorm(d)
        self.velocity = nn.Linear(d, self.action_dim)
        self.register_buffer("causal", torch.triu(torch.full((config.horizon, config.horizon), -math.inf), 1),
                             persistent=False)

    def _build_prefix(self, config, d: int) -> None:
        """The built-in prefix: frozen MiniLM + state / image-cell projections + a small transformer."""
        self.language = LanguageEncoder(config.encoder, config.max_tokens)  # frozen: not a submodule
        self.lang_in = nn.Linear(self.language.dim, d)
        self.entity_tokens = None
        self.flat_state_keys = list(self.state_keys)  # what the state token reads
        if config.entity_tokens and config.state:
            from robo.policy.vla.entities import EntityTokens, entity_layout, name_features, name_kinds, name_words

            layout = entity_layout(self.features.get(ENV_STATE) if ENV_STATE in self.state_keys else None)
            words = name_words(self.language, layout) if config.entity_grounding else None
            kinds = name_kinds(self.language, layout) if config.grounding_contrast else None
            self.entity_tokens = EntityTokens(layout, name_features(self.language, layout), d, words, kinds)
            self.flat_state_keys.remove(ENV_STATE)
        flat = sum(int(math.prod(self.features[k]["shape"])) for k in self.flat_state_keys)
        self.state_in = nn.Linear(flat, d) if flat else None
        if self.image_encoder is not None:
            c = self.image_encoder.map_shape[0]
            g = config.image_grid
            self.image_in = nn.Conv2d(c, d, 1)
            cells = g * g + (1 if config.keypoint_tokens else 0)
            self.image_pos = nn.Parameter(torch.randn(1, len(self.image_keys) * cells, d) * 0.02)
            self.keypoint_in = nn.Linear(config.vision.feature_dim, d) if config.keypoint_tokens else None
        # the instruction, pooled, for the camera encoder's FiLM layers (policy.film)
        self.film_in = nn.Sequential(nn.Linear(self.language.dim, d), nn.GELU()) if config.film else None
        self.kind = nn.Parameter(torch.randn(3, d) * 0.02)  # state / image / language token types
        layer = nn.TransformerEncoderLayer(d, config.n_heads, config.dim_feedforward, config.dropout,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.prefix = (nn.TransformerEncoder(layer, config.n_prefix_layers, enable_nested_tensor=False)
                       if config.n_prefix_layers else None)

    def film_dim(self) -> int:
        return self.config.dim_model if self.config.film else 0

    # ---- what the checkpoint records about the frozen encoder -----------------------------------
    def extra_config(self) -> dict:
        if self.backbone is not None:
            return {"backbone": self.backbone.identity}
        return {"language": self.language.identity}

    def check_extra_config(self, extra: dict, where: str) -> None:
        if self.backbone is not None:
            if "backbone" not in extra:
                raise RoboError(f"{where}: a vla checkpoint without its backbone's identity")
            self.backbone.check_identity(extra["backbone"], where)
            return
        if "language" not in extra:
            raise RoboError(f"{where}: a vla checkpoint without its language encoder's identity")
        self.language.check_identity(extra["language"], where)

    # ---- the prefix ----------------------------------------------------------------------------
    def _tasks(self, batch, b: int) -> list[str]:
        if self.config.blind:  # the no-language control: told nothing, whatever the batch says
            return [""] * b
        tasks = batch.get("task") if hasattr(batch, "get") else None
        if tasks is None:
            raise RoboError("vla reads the instruction (the dataset's tasks): this batch has no 'task'; "
                            "annotate the dataset (robo annotate) or record with env.task set")
        if isinstance(tasks, str):
            tasks = [tasks] * b
        if len(tasks) != b:
            raise RoboError(f"vla: {len(tasks)} instructions for a batch of {b}")
        return [str(t) for t in tasks]

    def encode_prefix(self, nobs, batch) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, P, d) prefix tokens and their (B, P) padding mask (True: padding)."""
        ref = next(iter(nobs.values()))
        b = ref.shape[0]
        if self.backbone is not None:
            images = [self.normalizer.unnormalize(k, nobs[k][:, -1]) for k in self.image_keys]  # pixels in [0, 1]
            state = torch.cat([nobs[k][:, -1].flatten(1) for k in self.state_keys], -1) if self.state_keys else None
            return self.backbone(images, state, self._tasks(batch, b))
        tokens, pads = [], []
        lang, mask = self.language(self._tasks(batch, b))
        lang, mask = lang.to(ref.device), mask.to(ref.device)
        if self.state_in is not None:
            state = torch.cat([nobs[k][:, -1].flatten(1) for k in self.flat_state_keys], -1)
            tokens.append(self.state_in(state)[:, None] + self.kind[0])
        if self.entity_tokens is not None:
            tokens.append(self.entity_tokens(nobs[ENV_STATE][:, -1].flatten(1), self.lang_in, lang, mask))
        if self.image_encoder is not None:
            cond = None
            if self.film_in is not None:  # the mean over the instruction's tokens of a learnt feature
                m = mask.float()[..., None]
                cond = (self.film_in(lang) * m).sum(1) / m.sum(1).clamp(min=1)
            g = self.config.image_grid
            cells = []
            for key in self.image_keys:
                fmap = self.image_encoder.feature_map(nobs[key][:, -1], cond)
                cells.append(self.image_in(F.adaptive_avg_pool2d(fmap, g)).flatten(2).transpose(1, 2))
                if self.keypoint_in is not None:
                    cells.append(self.keypoint_in(self.image_encoder.keypoints(fmap))[:, None])
            tokens.append(torch.cat(cells, 1) + self.image_pos + self.kind[1])
        n_fixed = sum(t.shape[1] for t in tokens)
        pads.append(torch.zeros(b, n_fixed, dtype=torch.bool, device=ref.device))
        if self.config.instruction_tokens:
            tokens.append(self.lang_in(lang) + self.kind[2])
            pads.append(~mask)
        x, pad = torch.cat(tokens, 1), torch.cat(pads, 1)
        if self.prefix is not None:
            x = self.prefix(x, src_key_padding_mask=pad)
        return x, pad

    # ---- the action expert ---------------------------------------------------------------------
    def velocity_of(self, x: torch.Tensor, tau: torch.Tensor, prefix: torch.Tensor, pad: torch.Tensor):
        h = self.action_in(x) + self.action_pos[:, : x.shape[1]]
        h = h + self.time_in(time_embedding(tau, self.config.dim_model))[:, None]
        h = self.expert(h, prefix, tgt_mask=self.causal[: x.shape[1], : x.shape[1]], memory_key_padding_mask=pad)
        return self.velocity(self.expert_norm(h))

    def loss(self, nobs, action, mask, batch):
        b = action.shape[0]
        if self.config.instruction_dropout > 0:  # the unconditioned velocity that guidance subtracts
            told = self._tasks(batch, b)
            drop = (torch.rand(b) < self.config.instruction_dropout).tolist()
            batch = {**batch, "task": ["" if d else t for t, d in zip(told, drop, strict=True)]}
        prefix, pad = self.encode_prefix(nobs, batch)
        beta = torch.distributions.Beta(self.config.time_beta_alpha, self.config.time_beta_beta)
        tau = (self.config.time_max * (1 - beta.sample((b,)))).to(action.device)
        noise = torch.randn_like(action)
        x = tau[:, None, None] * action + (1 - tau[:, None, None]) * noise
        err = (self.velocity_of(x, tau, prefix, pad) - (action - noise)) ** 2
        loss = self.masked_mean(err, mask)
        return loss, {"mse": loss.detach()}

    def _times(self) -> list[float]:
        k = self.config.num_inference_steps
        return [i / k for i in range(k)]

    def velocity_field(self, nobs, batch):
        """(batch size, device, velocity(x, i)) of one chunk's integration: the expert on the cached
        prefix, or with guidance_scale != 1 classifier-free guidance, the told and the untold
        velocities in one batch of 2B, combined as v_none + s (v_told - v_none)."""
        from robo.policy.vla.fast import ExpertCache

        prefix, pad = self.encode_prefix(nobs, batch)
        b, scale = prefix.shape[0], self.config.guidance_scale
        if scale == 1:
            return b, prefix.device, ExpertCache(self, prefix, pad, self._times()).velocity
        none, none_pad = self.encode_prefix(nobs, {**batch, "task": [""] * b})
        n = max(prefix.shape[1], none.shape[1])  # the instruction's tokens set the length: pad the shorter

        def padded(x, m):
            extra = n - x.shape[1]
            return (F.pad(x, (0, 0, 0, extra)), F.pad(m, (0, extra), value=True)) if extra else (x, m)

        (told, told_pad), (none, none_pad) = padded(prefix, pad), padded(none, none_pad)
        expert = ExpertCache(self, torch.cat([told, none]), torch.cat([told_pad, none_pad]), self._times())

        def velocity(x: torch.Tensor, i: int) -> torch.Tensor:
            v_told, v_none = expert.velocity(torch.cat([x, x]), i).chunk(2)
            return v_none + scale * (v_told - v_none)

        return b, prefix.device, velocity

    def predict_normalized(self, nobs, batch, generator):
        b, device, velocity = self.velocity_field(nobs, batch)
        k = self.config.num_inference_steps
        x = torch.randn((b, self.config.horizon, self.action_dim), generator=generator).to(device)
        for i in range(k):
            x = x + velocity(x, i) / k
        return x

    def predict_guided(self, obs, prefix_actions: torch.Tensor, delay: int, generator: torch.Generator | None = None,
                       guidance: str = "estimate") -> torch.Tensor:
        """Real-time chunking (deploy.rtc): the first `delay` actions frozen to the queued
        `prefix_actions` ((B, n, A)), the rest of the overlap pulled towards them through each
        step's clean-chunk estimate x + (1 - tau) v (estimate guidance; see UNetChunkPolicy)."""
        if guidance != "estimate":
            raise RoboError(f"vla supports deploy.rtc_guidance=estimate, not {guidance!r}")
        was_training = self.training
        self.eval()
        try:
            with torch.inference_mode():
                nobs = self.normalize_obs(obs)
                b, device, velocity = self.velocity_field(nobs, obs)
                queued = prefix_actions.to(device).float()
                target = torch.zeros(queued.shape[0], self.config.horizon, self.action_dim, device=device)
                n = min(queued.shape[1], self.config.horizon)
                target[:, :n] = self.normalizer.normalize("action", queued[:, :n])
                weights = soft_mask(n, delay, self.config.horizon, device=device)
                k = self.config.num_inference_steps
                x = torch.randn((b, self.config.horizon, self.action_dim), generator=generator).to(device)
                for i, t in enumerate(self._times()):
                    v = velocity(x, i)
                    estimate = x + (1 - t) * v
                    estimate = estimate + weights * (target - estimate)
                    x = x + (estimate - x) / ((1 - t) * k)
                chunk = self.normalizer.unnormalize("action", x)
                frozen = min(delay, queued.shape[1], chunk.shape[1])
                chunk[:, :frozen] = queued[:, :frozen]
                return chunk.clone()
        finally:
            self.train(was_training)
