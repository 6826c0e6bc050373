"""Schemas of the `policy` group, one dataclass per policy name (light: no torch import).

Every policy shares the fields of `PolicyConfig`: how many observation frames it reads
(`n_obs_steps`), how many actions it predicts per chunk (`horizon`) and how many of them it
executes before predicting again (`n_action_steps`). `delta_timestamps(fps, feature_keys)` turns
those into the loader's LeRobot-style `delta_timestamps`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

IMAGE_PREFIX = "observation.images."
STATE_KEYS = ("observation.state", "observation.environment_state")


def _default_normalization() -> dict[str, str]:
    # keys: a feature type (STATE, VISUAL, ACTION) or an exact feature key, which wins
    return {"STATE": "min_max", "VISUAL": "mean_std", "ACTION": "min_max"}


@dataclass
class VisionConfig:
    """The camera encoder: a small ResNet with a spatial-softmax keypoint head (plain torch)."""

    channels: list[int] = field(default_factory=lambda: [32, 64, 128])  # width of each stage
    blocks: int = 1  # residual blocks per stage (ResNet-18: 2)
    norm: str = "group"  # group | batch (batch: ResNet-18 weights load unchanged)
    maxpool: bool = True  # ResNet stem max-pool: stride 4 before stage 1 (ResNet-18 layout); 5x cheaper
    keypoints: int = 32  # spatial-softmax keypoints per camera
    feature_dim: int = 64  # features per camera after the keypoint head
    crop: Optional[list[int]] = None  # [h, w]: random crop in training, centre crop at inference
    pretrained: Optional[str] = None  # local .safetensors file with encoder weights; null: random init


@dataclass
class PolicyConfig:
    name: str = "base"
    n_obs_steps: int = 1
    horizon: int = 16
    n_action_steps: int = 8
    cameras: Optional[list[str]] = None  # null: every camera of the dataset; []: state only
    normalization: dict[str, str] = field(default_factory=_default_normalization)
    vision: VisionConfig = field(default_factory=VisionConfig)
    lr: float = 1e-3
    weight_decay: float = 1e-6
    # False: padded steps past an episode's end (the last action repeated) are learnt too, so the
    # policy holds still at the goal; True: they are left out of the loss (ACT's choice)
    mask_padding: bool = False
    use_ema: bool = False
    ema_power: float = 0.75
    ema_max_decay: float = 0.9999

    def obs_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    def action_delta_indices(self) -> list[int]:
        return list(range(self.horizon))

    def delta_timestamps(self, fps: float, feature_keys) -> dict[str, list[float]]:
        """The loader's delta_timestamps: the observation window and the action horizon in seconds."""
        keys = list(feature_keys)
        cams = camera_keys(self, keys)
        out = {k: [i / fps for i in self.obs_delta_indices()] for k in STATE_KEYS if k in keys}
        out.update({k: [i / fps for i in self.obs_delta_indices()] for k in cams})
        out["action"] = [i / fps for i in self.action_delta_indices()]
        return out


@dataclass
class BCConfig(PolicyConfig):
    name: str = "bc"
    hidden_dims: list[int] = field(default_factory=lambda: [256, 256, 256])
    dropout: float = 0.0


@dataclass
class ACTConfig(PolicyConfig):
    name: str = "act"
    normalization: dict[str, str] = field(
        default_factory=lambda: {"STATE": "mean_std", "VISUAL": "mean_std", "ACTION": "mean_std"})
    horizon: int = 32
    n_action_steps: int = 16
    dim_model: int = 128
    n_heads: int = 4
    dim_feedforward: int = 256
    n_encoder_layers: int = 2
    n_decoder_layers: int = 1
    n_vae_encoder_layers: int = 2
    latent_dim: int = 32
    use_vae: bool = True
    kl_weight: float = 10.0
    dropout: float = 0.0
    temporal_ensemble_coeff: Optional[float] = None
    mask_padding: bool = True
    lr: float = 5e-4  # CPU budgets are short; act_gpu: 1e-5 (paper)
    weight_decay: float = 1e-4


@dataclass
class UNetPolicyConfig(PolicyConfig):
    """Shared by diffusion and flow so the two compare on the same backbone."""

    n_obs_steps: int = 2
    horizon: int = 16
    n_action_steps: int = 8
    down_dims: list[int] = field(default_factory=lambda: [32, 64, 128])
    kernel_size: int = 5
    n_groups: int = 8
    time_embed_dim: int = 128
    num_inference_steps: int = 10
    lr: float = 1e-3  # CPU budgets are short (a few thousand steps); the *_gpu presets: 1e-4 (paper)
    weight_decay: float = 1e-6
    use_ema: bool = True

    def action_delta_indices(self) -> list[int]:
        # the chunk starts at the oldest observation frame (Diffusion Policy's layout)
        return list(range(1 - self.n_obs_steps, 1 - self.n_obs_steps + self.horizon))


@dataclass
class DiffusionConfig(UNetPolicyConfig):
    name: str = "diffusion"
    num_train_timesteps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"  # squaredcos_cap_v2 | linear | scaled_linear
    beta_start: float = 1e-4
    beta_end: float = 0.02
    prediction_type: str = "sample"  # sample | epsilon
    clip_sample: bool = True
    clip_sample_range: float = 1.0


@dataclass
class FlowConfig(UNetPolicyConfig):
    name: str = "flow"
    time_beta_alpha: float = 1.5
    time_beta_beta: float = 1.0
    time_max: float = 0.999  # s in tau = s * (1 - Beta(alpha, beta))
    time_scale: float = 1000.0  # tau is embedded as tau * time_scale


POLICY_SCHEMAS = {"bc": BCConfig, "act": ACTConfig, "diffusion": DiffusionConfig, "flow": FlowConfig}


def camera_keys(cfg: PolicyConfig, feature_keys) -> list[str]:
    """The camera feature keys a policy reads, in dataset order."""
    keys = [k for k in feature_keys if k.startswith(IMAGE_PREFIX)]
    if cfg.cameras is None:
        return keys
    wanted = [c if c.startswith(IMAGE_PREFIX) else IMAGE_PREFIX + c for c in cfg.cameras]
    missing = [w for w in wanted if w not in keys]
    if missing:
        from robo.errors import RoboError

        raise RoboError(
            f"policy.cameras names {missing} but the dataset has cameras {keys}: fix policy.cameras"
        )
    return wanted


def _build(cls: type, data: Mapping[str, Any]) -> Any:
    kwargs = {}
    names = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in data.items():
        if key not in names:
            from robo.errors import RoboError

            raise RoboError(f"policy config has unknown key '{key}' for {cls.__name__}")
        if key == "vision" and isinstance(value, Mapping):
            value = _build(VisionConfig, value)
        kwargs[key] = value
    return cls(**kwargs)


def policy_config(cfg: Any) -> PolicyConfig:
    """A typed policy config from a dataclass, a mapping or an OmegaConf node (picked by `name`)."""
    if isinstance(cfg, PolicyConfig):
        return cfg
    if type(cfg).__module__.startswith("omegaconf"):  # a DictConfig (also a Mapping): plain containers
        from omegaconf import OmegaConf

        cfg = OmegaConf.to_container(cfg, resolve=True)
    data = dict(cfg)
    name = data.get("name")
    if name not in POLICY_SCHEMAS:
        from robo.registry import suggest
        from robo.errors import RoboError

        raise RoboError(f"unknown policy '{name}'{suggest(str(name), list(POLICY_SCHEMAS))}")
    return _build(POLICY_SCHEMAS[name], data)


def to_dict(cfg: PolicyConfig) -> dict[str, Any]:
    return dataclasses.asdict(cfg)
