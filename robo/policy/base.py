"""The one policy interface every policy implements.

A policy is built from the dataset's features (LeRobot info.json format) and its normalisation
stats. Keys are LeRobot's: "observation.state" (B, [T,] D), "observation.images.<cam>"
(B, [T,] 3, H, W) float in [0, 1] (uint8 HWC from an env is accepted too), "action" (B, H, A),
"action_is_pad" (B, H), "task" (a str or a list of B str: read by language-conditioned policies,
ignored by the others). Two ways to serve:

- `predict_action_chunk(obs)` -> (B, H, A): the actions from the current step on, unnormalised;
  `obs` holds either one frame or a window of frames (the last n_obs_steps are used). This is
  what a chunk-by-chunk server calls.
- `select_action(obs)` -> (B, A): one action per call for a closed loop; keeps the observation
  history and a queue of n_action_steps actions; `reset()` between episodes.

A policy instance serves one caller at a time (it keeps queues and reuses inference buffers);
use one instance per thread or process.
"""

from __future__ import annotations

import math
import re
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from torch import nn

from robo.dataset.features import ENV_STATE, IMAGE_PREFIX, STATE
from robo.errors import RoboError
from robo.policy.config import PolicyConfig, camera_keys
from robo.policy.normalize import Normalizer


def _numel(shape) -> int:
    return int(math.prod(int(s) for s in shape))


def observation_to_batch(obs: Mapping[str, Any], device: torch.device | str = "cpu",
                         task: str | None = None) -> dict[str, Any]:
    """One env observation, or a window of them (numpy, images uint8 [T,] H x W x 3) -> a batch of
    one for the policy."""
    out: dict[str, Any] = {}
    for key, value in obs.items():
        if not key.startswith("observation."):
            continue
        t = torch.from_numpy(np.array(value))  # a copy: frames off the wire are read-only
        if key.startswith(IMAGE_PREFIX):
            t = t.movedim(-1, -3).float().div_(255.0)
        out[key] = t.float().unsqueeze(0).to(device)  # (1, [T,] ...): one frame or a window
    if task is not None:
        out["task"] = [task]
    return out


def resize_images(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """(..., C, H, W) float images scaled to `size` (bilinear, antialiased): the reference for the
    training loader's scaling while decoding (tests/dataset/test_stream.py states the tolerance)."""
    lead = x.shape[:-3]
    y = torch.nn.functional.interpolate(x.reshape(-1, *x.shape[-3:]), size=size, mode="bilinear",
                                        antialias=True, align_corners=False)
    return y.reshape(*lead, *y.shape[-3:])


def state_keys(config: PolicyConfig, features: Mapping[str, Any]) -> list[str]:
    """The state features a policy reads: observation.state (policy.state), and the simulator's
    object poses only when its config asks (policy.environment_state: an oracle, never by default)."""
    keys = [STATE] if config.state and STATE in features else []
    if config.environment_state:
        if ENV_STATE not in features:
            raise RoboError(f"policy.environment_state=true: the dataset has no {ENV_STATE} (record it with "
                            "env.environment_state=true, or set policy.environment_state=false)")
        keys.append(ENV_STATE)
    return keys


class Policy(nn.Module):
    """Base class: features, normalisation, observation windows, the action queue."""

    name = "base"

    def __init__(self, config: PolicyConfig, features: Mapping[str, Mapping[str, Any]],
                 stats: Mapping[str, Any] | None, *, load_pretrained: bool = True):
        super().__init__()
        self.config = config
        self.features = {k: dict(v) for k, v in features.items()}
        if "action" not in features:
            raise RoboError("dataset features have no 'action': a policy needs one to learn")
        self.action_dim = _numel(features["action"]["shape"])
        self.state_keys = state_keys(config, features)
        self.image_keys = camera_keys(config, list(features))
        self.state_dim = sum(_numel(features[k]["shape"]) for k in self.state_keys)
        self.task_words = [w.lower() for w in config.task_words]
        if not self.state_keys and not self.image_keys:
            raise RoboError("the policy reads neither observation.state nor a camera (policy.state, policy.cameras): "
                            "nothing to condition on")
        used = [*self.state_keys, *self.image_keys, "action"]
        self.normalizer = Normalizer({k: features[k] for k in used}, stats, config.normalization)
        self.image_encoder = None
        if self.image_keys:
            from robo.policy.vision import ImageEncoder

            shapes = {tuple(features[k]["shape"]) for k in self.image_keys}
            if len(shapes) > 1:
                raise RoboError(f"cameras {self.image_keys} differ in shape {sorted(shapes)}: use one size")
            h, w, c = shapes.pop()  # LeRobot stores (height, width, channels)
            h, w = config.image_size() or (h, w)
            self.image_encoder = ImageEncoder(config.vision, (c, h, w), self.film_dim())
            if load_pretrained and config.vision.pretrained:
                self.image_encoder.load_pretrained(config.vision.pretrained)
        self._obs_history: deque | None = None
        self._action_queue: deque = deque()
        self._rtc, self._leftover = False, None  # serving option (set_execution) and what a chunk left

    # ---- sizes ---------------------------------------------------------------------------------
    @property
    def chunk_length(self) -> int:
        """Actions returned by predict_action_chunk (from the current step on)."""
        return self.config.chunk_length

    def film_dim(self) -> int:
        """Size of the task features the camera encoder is conditioned on (policy.film); 0: none."""
        return len(self.task_words) if self.config.film else 0

    @property
    def input_keys(self) -> list[str]:
        """The observation features the policy reads."""
        return [*self.state_keys, *self.image_keys]

    @property
    def obs_feature_dim(self) -> int:
        """Size of one frame's flat feature vector (state + camera features)."""
        cams = len(self.image_keys) * (self.image_encoder.feature_dim if self.image_encoder else 0)
        return self.state_dim + cams + len(self.task_words)

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    # ---- what a checkpoint records beyond the weights ---------------------------------------------
    def extra_config(self) -> dict[str, Any]:
        """JSON the checkpoint keeps for this policy (e.g. a frozen encoder's identity)."""
        return {}

    def check_extra_config(self, extra: Mapping[str, Any], where: str) -> None:
        """Refuse a checkpoint whose recorded extra config this build does not match."""

    # ---- observations ----------------------------------------------------------------------------
    def _frame_ndim(self, key: str) -> int:
        return 3 if key in self.image_keys else 1

    def _window(self, obs: Mapping[str, Any], key: str) -> torch.Tensor:
        """obs[key] as (B, n_obs_steps, ...) float on the policy's device."""
        x = torch.as_tensor(obs[key], device=self.device)
        if key in self.image_keys:
            if x.dtype == torch.uint8:
                x = x.float() / 255.0
            if x.shape[-1] == 3 and x.shape[-3] != 3:  # HWC from an env
                x = x.movedim(-1, -3)
            size = self.config.image_size()
            if size and tuple(x.shape[-2:]) != size:  # a camera at its own resolution (inference)
                x = resize_images(x.float(), size)
        x = x.float()
        if x.ndim == self._frame_ndim(key) + 1:  # one frame
            x = x.unsqueeze(1)
        n = self.config.n_obs_steps
        if x.shape[1] >= n:
            return x[:, x.shape[1] - n:]
        pad = x[:, :1].expand(-1, n - x.shape[1], *x.shape[2:])  # too short: repeat the oldest
        return torch.cat([pad, x], 1)

    def task_words_of(self, obs: Mapping[str, Any], b: int) -> torch.Tensor:
        """(B, W) multi-hot: which of policy.task_words each instruction names (whole words)."""
        tasks = obs.get("task") if hasattr(obs, "get") else None
        if tasks is None:
            raise RoboError(f"policy.task_words={self.task_words}: this batch has no 'task' (the instruction); "
                            "annotate the dataset (robo annotate) or give the instruction")
        tasks = [tasks] * b if isinstance(tasks, str) else list(tasks)
        said = [set(re.findall(r"[\w-]+", str(t).lower())) for t in tasks]
        return torch.tensor([[float(w in s) for w in self.task_words] for s in said], device=self.device)

    def normalize_obs(self, obs: Mapping[str, Any]) -> dict[str, torch.Tensor]:
        missing = [k for k in (*self.state_keys, *self.image_keys) if k not in obs]
        if missing:
            raise RoboError(f"observation lacks {missing}; the policy was trained on them")
        nobs = {k: self.normalizer.normalize(k, self._window(obs, k)) for k in (*self.state_keys, *self.image_keys)}
        if self.task_words:  # constant over the window: the instruction does not change within it
            b = next(iter(nobs.values())).shape[0]
            nobs["task_words"] = self.task_words_of(obs, b)[:, None].expand(-1, self.config.n_obs_steps, -1)
        return nobs

    def encode_obs(self, nobs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Normalised obs windows -> (B, T, obs_feature_dim): state and per-camera features."""
        parts = [nobs[k].flatten(2) for k in self.state_keys]
        if self.image_keys:
            imgs = torch.stack([nobs[k] for k in self.image_keys], 2)  # (B, T, ncam, C, H, W)
            b, t, n = imgs.shape[:3]
            cond = None
            if self.image_encoder.film is not None:  # the task words, per frame and camera
                cond = nobs["task_words"][:, :, None].expand(-1, -1, n, -1).flatten(0, 2)
            feats = self.image_encoder(imgs.flatten(0, 2), cond).reshape(b, t, n * self.image_encoder.feature_dim)
            parts.append(feats)
        if self.task_words:
            parts.append(nobs["task_words"])
        return torch.cat(parts, -1)

    # ---- training ------------------------------------------------------------------------------
    def compute_loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """Loss on a loader batch (LeRobot keys); returns (loss, figures to log)."""
        nobs = self.normalize_obs(batch)
        if self.training and self.config.state_noise > 0:
            for k in self.state_keys:
                nobs[k] = nobs[k] + self.config.state_noise * torch.randn_like(nobs[k])
        action = self.normalizer.normalize("action", batch["action"].to(self.device).float())
        pad = batch.get("action_is_pad") if self.config.mask_padding else None
        mask = (~pad.to(self.device)).float() if pad is not None else torch.ones(action.shape[:2], device=self.device)
        return self.loss(nobs, action, mask, batch)

    def forward(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """Training: (loss, figures) on a loader batch, as LeRobot's policies do; the trainer's
        wrappers (precision, DDP) act on forward."""
        return self.compute_loss(batch)

    def loss(self, nobs, action, mask, batch) -> tuple[torch.Tensor, dict[str, float]]:
        raise NotImplementedError

    @staticmethod
    def masked_mean(err: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Mean of (B, H, A) errors over the steps that are not padding."""
        weights = mask[..., None].expand_as(err)
        return (err * weights).sum() / weights.sum().clamp_min(1.0)

    # ---- inference -----------------------------------------------------------------------------
    def predict_normalized(self, nobs: dict[str, torch.Tensor], batch: Mapping[str, Any],
                           generator: torch.Generator | None) -> torch.Tensor:
        """(B, chunk_length, A) normalised actions from normalised obs windows."""
        raise NotImplementedError

    def predict_action_chunk(self, obs: Mapping[str, Any],
                             generator: torch.Generator | None = None) -> torch.Tensor:
        """(B, chunk_length, A) actions from the current step on; `generator` fixes the noise."""
        was_training = self.training
        self.eval()
        try:
            with torch.inference_mode():
                nobs = self.normalize_obs(obs)
                chunk = self.predict_normalized(nobs, obs, generator)
                return self.normalizer.unnormalize("action", chunk)
        finally:
            self.train(was_training)

    def set_execution(self, n_action_steps: int | None = None, temporal_ensemble_coeff: float | None = None,
                      num_inference_steps: int | None = None, rtc: bool | None = None,
                      guidance_scale: float | None = None) -> None:
        """Change inference-only settings at serving time (e.g. eval options), without retraining:
        actions executed per chunk, ACT's temporal ensembling, denoising / Euler steps, `rtc`:
        each new chunk continues the actions the previous one had left (policies with predict_guided),
        and vla's classifier-free `guidance_scale`."""
        import dataclasses

        if rtc is not None:
            if rtc and not hasattr(self, "predict_guided"):
                raise RoboError(f"rtc: {self.name} has no real-time chunking (diffusion, flow and vla have)")
            self._rtc = bool(rtc)
        changes = {}
        if n_action_steps is not None:
            if not 1 <= n_action_steps <= self.chunk_length:
                raise RoboError(f"n_action_steps={n_action_steps} must be in 1..{self.chunk_length}")
            changes["n_action_steps"] = n_action_steps
        if temporal_ensemble_coeff is not None:
            if not hasattr(self.config, "temporal_ensemble_coeff"):
                raise RoboError(f"temporal ensembling is an act option; {self.name} has none")
            changes.update(temporal_ensemble_coeff=temporal_ensemble_coeff, n_action_steps=1)
        if num_inference_steps is not None:
            if not hasattr(self.config, "num_inference_steps"):
                raise RoboError(f"num_inference_steps={num_inference_steps}: {self.name} predicts its chunk in "
                                "one pass (a diffusion, flow or vla option)")
            changes["num_inference_steps"] = num_inference_steps
        if guidance_scale is not None:
            if not hasattr(self.config, "guidance_scale"):
                raise RoboError(f"guidance_scale={guidance_scale}: {self.name} has no classifier-free guidance "
                                "(a vla option)")
            changes["guidance_scale"] = guidance_scale
        from robo.config.schema import Invalid

        try:
            self.config = dataclasses.replace(self.config, **changes)
        except Invalid as exc:
            raise RoboError(f"policy.{exc.key}: {exc.message}") from None
        self.execution_changed()
        self.reset()

    def execution(self) -> dict:
        """The inference-only settings in force (what eval records with its metrics)."""
        keys = ("n_action_steps", "num_inference_steps", "temporal_ensemble_coeff", "guidance_scale")
        out = {k: getattr(self.config, k) for k in keys if hasattr(self.config, k)}
        if hasattr(self, "predict_guided"):
            out["rtc"] = self._rtc
        return out

    def inputs(self) -> dict:
        """What the policy reads (eval records it, the report states it): its observation features, and
        the task as the instruction's text (a language model), as task words, or not at all."""
        told = type(self.config).reads_instruction and not getattr(self.config, "blind", False)
        task = "instruction" if told else "task words" if self.task_words else None
        return {"observations": list(self.input_keys), "task": task}

    def execution_changed(self) -> None:
        """Hook: rebuild what derives from the inference settings (e.g. a sampling plan)."""

    def reset(self) -> None:
        """Forget the observation history and queued actions (call at each episode start)."""
        self._obs_history = None
        self._action_queue.clear()
        self._leftover = None

    def _push_obs(self, obs: Mapping[str, Any]) -> dict[str, Any]:
        """Add one frame to the history; the window of the last n_obs_steps frames."""
        keys = (*self.state_keys, *self.image_keys)
        frame = {k: self._window({k: obs[k]}, k)[:, -1] for k in keys}
        if self._obs_history is None:
            self._obs_history = deque([frame] * self.config.n_obs_steps, maxlen=self.config.n_obs_steps)
        else:
            self._obs_history.append(frame)
        window: dict[str, Any] = {k: torch.stack([f[k] for f in self._obs_history], 1) for k in keys}
        if "task" in obs:
            window["task"] = obs["task"]
        return window

    def select_action(self, obs: Mapping[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        """(B, A): the next action; predicts a chunk when the queue of n_action_steps is empty."""
        window = self._push_obs(obs)
        if not self._action_queue:
            if self._rtc and self._leftover is not None:  # delay 0: nothing runs while it is computed
                chunk = self.predict_guided(window, self._leftover, 0, generator)
            else:
                chunk = self.predict_action_chunk(window, generator)
            n = self.config.n_action_steps
            self._action_queue.extend(chunk[:, :n].unbind(1))
            self._leftover = chunk[:, n:] if n < chunk.shape[1] else None
        return self._action_queue.popleft()
