"""Schemas shared by the policies (light: no torch import). Each policy's own schema lives in its
package (`robo/policy/<name>/__init__.py`) and builds the policy: `config.build(features, stats)`.

Every policy reads `n_obs_steps` observation frames, predicts `horizon` actions per chunk and
executes `n_action_steps` of them before predicting again; `delta_timestamps(fps, keys)` turns
that into the loader's LeRobot-style `delta_timestamps`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Optional

from robo.config.schema import Invalid, Schema, param
from robo.dataset.features import IMAGE_PREFIX, STATE_KEYS
from robo.errors import RoboError

NORMALIZATION_MODES = ("mean_std", "min_max", "identity")


@dataclass
class VisionConfig(Schema):
    """The camera encoder: a small ResNet with a spatial-softmax keypoint head (plain torch)."""

    channels: list[int] = param("width of each ResNet stage (ResNet-18: [64, 128, 256, 512])")
    blocks: int = param("residual blocks per stage (ResNet-18: 2)", min=1)
    norm: str = param("normalisation layers; batch: ResNet-18 weights load unchanged; frozen: batch norm with "
                      "fixed statistics (ACT's over pretrained weights)", choices=("group", "batch", "frozen"))
    maxpool: bool = param("stem max-pool (stride 4 before stage 1): 96x96 images -> 6x6 maps, 5x cheaper")
    keypoints: int = param("spatial-softmax keypoints per camera", min=1)
    feature_dim: int = param("features per camera after the keypoint head", min=1)
    resize: Optional[list[int]] = param("[h, w]: camera frames scaled to this size (while decoding in training, "
                                        "in torch at inference), before the crop; null: as recorded")
    crop: Optional[list[int]] = param("[h, w]: random crop in training, centre crop at inference; null: none")
    pretrained: Optional[str] = param("local .safetensors file with encoder weights; null: random init")

    def check(self) -> None:
        if not self.channels:
            raise Invalid("channels", "list at least one stage width")
        if self.crop is not None and (len(self.crop) != 2 or min(self.crop) < 1):
            raise Invalid("crop", "must be [height, width] or null")
        if self.resize is not None and (len(self.resize) != 2 or min(self.resize) < 1):
            raise Invalid("resize", "must be [height, width] or null")


@dataclass
class PolicyConfig(Schema):
    name: str = param("the policy (its package under robo/policy/)")
    n_obs_steps: int = param("observation frames the policy reads (the current one and earlier ones)", min=1)
    horizon: int = param("actions predicted per chunk", min=1)
    n_action_steps: int = param("actions executed per chunk before predicting the next one", min=1)
    cameras: Optional[list[str]] = param("camera names to read; null: every camera of the dataset; []: state only")
    normalization: dict[str, str] = param("mode per feature type (STATE, VISUAL, ACTION) or exact feature key: "
                                          "mean_std | min_max (to [-1, 1]) | identity")
    state: bool = param("read observation.state; false: cameras (and task words) only")
    environment_state: bool = param("read observation.environment_state when the dataset has it: the objects' "
                                    "poses from the simulator, an oracle a real robot does not have (deploy "
                                    "asks the robot for it); false: never read, even when recorded")
    state_noise: float = param("training only: std of Gaussian noise added to the normalised observation.state, "
                               "so the arm's pose alone cannot pick out the demonstration to replay; 0: none", min=0)
    vision: VisionConfig = param("camera encoder")
    lr: float = param("AdamW learning rate (train.lr overrides)")
    weight_decay: float = param("AdamW weight decay (train.weight_decay overrides)")
    steps_factor: float = param("this policy trains round(steps_factor x train.steps) steps, so a pipeline can "
                                "give one policy a longer budget and train.steps still scales them all", min=0.0)
    mask_padding: bool = param("true: steps past an episode's end are left out of the loss; false: learnt "
                               "(the last action repeated, so the policy holds still at the goal)")
    task_words: list[str] = param("a task-id control without language: the instruction enters as a multi-hot "
                                  "of which of these words it names (e.g. the objects and targets); [] for none")
    film: bool = param("condition the camera encoder on the task (FiLM: each ResNet stage scaled and shifted per "
                       "channel by the task words or, in vla, the instruction), so its map can pick out the named "
                       "object; false: the cameras are read without the task")
    use_ema: bool = param("serve an exponential moving average of the weights")
    ema_power: float = param("EMA warm-up: decay = 1 - (1 + step) ** -power")
    ema_max_decay: float = param("EMA decay cap")

    # whether the policy's observation encoding (Policy.encode_obs) carries task_words
    task_words_supported: ClassVar[bool] = True
    # whether the policy reads the instruction itself (then `film` conditions on it, task_words or not)
    reads_instruction: ClassVar[bool] = False

    def check(self) -> None:
        if self.steps_factor <= 0:
            raise Invalid("steps_factor", f"{self.steps_factor} must be > 0 (1: train.steps)")
        if self.task_words and not self.task_words_supported:
            raise Invalid("task_words", f"{self.name} does not read task words: set [] (or use bc, diffusion, flow)")
        if self.film and not (self.task_words or self.reads_instruction):
            raise Invalid("film", f"{self.name} has no task input to condition its cameras on: set task_words "
                          "(or use vla), or film: false")
        if len({w.lower() for w in self.task_words}) != len(self.task_words):
            raise Invalid("task_words", f"{self.task_words}: list each word once")
        bad = {k: v for k, v in self.normalization.items() if v not in NORMALIZATION_MODES}
        if bad:
            key, mode = next(iter(bad.items()))
            raise Invalid(f"normalization.{key}", f"unknown mode '{mode}' (use {', '.join(NORMALIZATION_MODES)})")
        if self.n_action_steps > self.chunk_length:
            raise Invalid("n_action_steps", f"must be in 1..{self.chunk_length}, the actions a chunk "
                          f"returns (horizon={self.horizon}, n_obs_steps={self.n_obs_steps})")

    @property
    def chunk_length(self) -> int:
        """Actions a chunk returns from the current step on."""
        return self.horizon

    def obs_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    def action_delta_indices(self) -> list[int]:
        return list(range(self.horizon))

    def image_size(self) -> tuple[int, int] | None:
        """(height, width) the policy reads camera frames at, when it scales them (vision.resize)."""
        return tuple(int(v) for v in self.vision.resize) if self.vision.resize else None

    def delta_timestamps(self, fps: float, feature_keys) -> dict[str, list[float]]:
        """The loader's delta_timestamps: the observation window and the action horizon in seconds."""
        keys = list(feature_keys)
        cams = camera_keys(self, keys)
        out = {k: [i / fps for i in self.obs_delta_indices()] for k in STATE_KEYS if k in keys}
        out.update({k: [i / fps for i in self.obs_delta_indices()] for k in cams})
        out["action"] = [i / fps for i in self.action_delta_indices()]
        return out

    def build(self, features: Mapping[str, Any], stats: Mapping[str, Any] | None, *,
              load_pretrained: bool = True) -> Any:
        """The policy (an nn.Module) for a dataset's features and normalisation statistics."""
        raise NotImplementedError(f"{type(self).__name__} does not say how to build its policy")


@dataclass
class UNetChunkConfig(PolicyConfig):
    """Shared by diffusion and flow, so the two compare on the same backbone."""

    down_dims: list[int] = param("U-Net widths per level ([32, 64, 128]: 1.4 M parameters; "
                                 "[256, 512, 1024]: the paper's)")
    kernel_size: int = param("temporal convolution kernel", min=1)
    n_groups: int = param("GroupNorm groups", min=1)
    time_embed_dim: int = param("size of the diffusion-step / flow-time embedding", min=2)
    num_inference_steps: int = param("denoising (diffusion) or Euler (flow) steps at inference", min=1)

    @property
    def chunk_length(self) -> int:
        # the chunk starts at the oldest observation frame (Diffusion Policy's layout)
        return self.horizon - self.n_obs_steps + 1

    @property
    def downsampling(self) -> int:
        return 2 ** (len(self.down_dims) - 1)

    def check(self) -> None:
        if not self.down_dims:
            raise Invalid("down_dims", "list at least one level width")
        if self.horizon % self.downsampling:
            raise Invalid("horizon", f"must be a multiple of {self.downsampling} "
                          f"(2 ** (len(down_dims) - 1), the U-Net's downsampling)")
        if any(d % self.n_groups for d in self.down_dims):
            raise Invalid("down_dims", f"{self.down_dims}: every width must be a multiple of n_groups={self.n_groups}")
        if self.chunk_length < 1:
            raise Invalid("horizon", f"must be at least n_obs_steps={self.n_obs_steps}")
        super().check()

    def action_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1 - self.n_obs_steps + self.horizon))


def camera_keys(cfg: PolicyConfig, feature_keys) -> list[str]:
    """The camera feature keys a policy reads, in dataset order."""
    keys = [k for k in feature_keys if k.startswith(IMAGE_PREFIX)]
    if cfg.cameras is None:
        return keys
    wanted = [c if c.startswith(IMAGE_PREFIX) else IMAGE_PREFIX + c for c in cfg.cameras]
    missing = [w for w in wanted if w not in keys]
    if missing:
        raise RoboError(f"policy.cameras names {missing} but the dataset has cameras {keys}: fix policy.cameras")
    return wanted


def policy_config(cfg: Any) -> PolicyConfig:
    """A policy's typed config from a validated node, a schema instance, or a plain mapping (a
    checkpoint's config.json): the schema is the one of the policy named by `name`."""
    from robo.config.validate import plugin_config

    return plugin_config("policy", cfg)


def to_dict(cfg: PolicyConfig) -> dict[str, Any]:
    return dataclasses.asdict(cfg)
