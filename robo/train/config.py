"""Schema of the `train` node (light: no torch import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from robo.config.schema import Invalid, Schema, param


@dataclass
class LoaderConfig(Schema):
    """How training reads the dataset: a decoded-frame cache, or streaming when it would not fit."""

    mode: str = param("auto: the frame cache when it fits cache_gb, else streaming; cache | stream",
                      choices=("auto", "cache", "stream"))
    cache_gb: Optional[float] = param("frame-cache budget in GiB; null: half the free disk under the cache "
                                      "folder ($ROBO_CACHE_DIR), at most $ROBO_CACHE_MAX_GB (20)", min=0.0)
    workers: Optional[int] = param("decoding threads (cache building, streaming; DataLoader processes for other "
                                   "datasets); null: one per core", min=0)
    segment_frames: int = param("streaming: frames per decoded segment (cut at key frames)", min=1)
    shuffle_segments: int = param("streaming: segments per shuffle chunk (more: better shuffling, more memory)",
                                  min=1)


@dataclass
class TrainConfig(Schema):
    steps: int = param("optimiser steps in total (a resumed run ends at the same step)", min=1)
    batch_size: int = param("samples per step and device", min=1)
    lr: Optional[float] = param("AdamW learning rate; null: the policy's lr")
    weight_decay: Optional[float] = param("AdamW weight decay; null: the policy's weight_decay")
    betas: list[float] = param("AdamW betas")
    warmup_steps: int = param("linear warm-up steps, then cosine decay", min=0)
    min_lr_ratio: float = param("the cosine ends at min_lr_ratio * lr", min=0.0)
    grad_clip: float = param("max gradient norm; 0 disables clipping", min=0.0)
    precision: str = param("Lightning precision", choices=("32-true", "bf16-mixed", "16-mixed", "bf16-true"))
    compile: bool = param("torch.compile the policy's training step (nn.Module.compile; the checkpoint is "
                          "unchanged): its compile time is paid at the start of every run")
    channels_last: bool = param("camera encoders' weights and activations in channels-last layout (NHWC): the "
                                "same model, faster convolutions; no effect on a policy without cameras")
    seed: int = param("seed of the weights, the data order and the noise")
    deterministic: bool = param("deterministic kernels (exact resume equivalence needs them)")
    accelerator: str = param("Lightning accelerator: auto | cpu | gpu | cuda | mps")
    devices: str = param("Lightning devices: auto | N | \"0,1\"")
    strategy: str = param("Lightning strategy: auto | ddp (several GPUs or nodes; the same config scales out)")
    num_nodes: int = param("nodes for DDP", min=1)
    loader: LoaderConfig = param("the training data loader")
    threads: Optional[int] = param("torch CPU threads; null: every core (right when one stage runs at a "
                                   "time); 1 for jobs run side by side, which oversubscribe otherwise")
    resume: bool = param("continue from the checkpoint at paths.checkpoint")
    stop_after: Optional[int] = param("stop (with a checkpoint) after this step, e.g. for a time-limited job")
    save_every: int = param("checkpoint every N steps and at the end", min=1)
    keep_checkpoints: int = param("checkpoints kept: the latest at paths.checkpoint, older ones in "
                                  ".<checkpoint>.history/", min=1)
    log_every: int = param("log loss, lr and samples/s every N steps", min=1)
    val_episodes: int = param("episodes held out of training (spread evenly over the dataset) for a validation "
                              "loss: a training loss far below it means the policy memorises its demos", min=0)
    val_every: int = param("steps between validations, a multiple of log_every; also at the last step", min=1)
    val_batches: int = param("batches of batch_size per validation (at most one pass over the held-out "
                             "windows); the same windows and noise each time, so the figures compare", min=1)

    def check(self) -> None:
        if len(self.betas) != 2:
            raise Invalid("betas", "must be two numbers, e.g. [0.95, 0.999]")
        if self.threads is not None and self.threads < 1:
            raise Invalid("threads", "must be >= 1 or null")
        if self.stop_after is not None and self.stop_after < 1:
            raise Invalid("stop_after", "must be >= 1 or null")
        if self.val_episodes and self.val_every % self.log_every:
            raise Invalid("val_every", f"{self.val_every} is not a multiple of log_every ({self.log_every}): "
                          "validations fall on logged steps")
