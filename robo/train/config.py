"""Schema of the `train` config node (light: no torch import)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class TrainConfig:
    steps: int = 2000  # optimiser steps in total (a resumed run ends at the same step)
    batch_size: int = 64  # per device
    lr: Optional[float] = None  # null: the policy's lr
    weight_decay: Optional[float] = None  # null: the policy's weight_decay
    betas: list[float] = field(default_factory=lambda: [0.95, 0.999])  # AdamW
    warmup_steps: int = 100  # linear warm-up, then cosine decay to min_lr_ratio * lr
    min_lr_ratio: float = 0.0
    grad_clip: float = 10.0  # max gradient norm; 0 disables
    precision: str = "32-true"  # Lightning precision: 32-true | bf16-mixed | 16-mixed
    seed: int = 0
    deterministic: bool = True  # deterministic kernels (resume equivalence needs them)
    accelerator: str = "auto"  # auto | cpu | gpu
    devices: str = "auto"  # auto | N | "0,1" (Lightning's devices)
    strategy: str = "auto"  # auto | ddp | ddp_find_unused_parameters_true ...
    num_nodes: int = 1
    num_workers: int = 0  # data-loader worker processes
    # torch CPU threads of the training process. None: torch's default (every core), right when
    # one stage runs at a time (dvc repro: ACT trains 1.45x faster on 2 cores than with 1 thread).
    # 1 for jobs run side by side: two 2-thread ACT jobs on 2 cores took 2.3x as long as two
    # 1-thread ones.
    threads: Optional[int] = None
    resume: bool = False  # continue from the checkpoint at paths.checkpoint
    stop_after: Optional[int] = None  # stop (with a checkpoint) after this step; resume later
    save_every: int = 500  # checkpoint every N steps (and at the end)
    log_every: int = 25  # loss / lr / samples-per-second logging interval
    # null: next to the checkpoint folder, <paths.checkpoint>_metrics.json / _loss.tsv (resolved at
    # run time, so a `paths.checkpoint=...` override moves them along)
    metrics_file: Optional[str] = None  # DVC metrics: final loss, samples/s, data wait
    curve_file: Optional[str] = None  # DVC plot: step, loss, lr
