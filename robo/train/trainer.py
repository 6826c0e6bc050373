"""Training a policy on Lightning Fabric, resumable to the same end point.

`train()` reads a dataset folder and calls `fit()`, the loop, which reads top to bottom: Fabric
(accelerator, precision, DDP), the policy, AdamW, the EMA, the TrainState, then one optimiser
step per batch. Everything a resumed run needs is the TrainState: step, weights, AdamW moments,
EMA shadow and RNG state, saved in the checkpoint and restored in one place before the first
resumed step. The learning rate is a pure function of the step (`lr_factor`) and the data order
a pure function of (seed, step) (`ResumableSampler` over the frame cache, or the chunked
shuffle of `robo.dataset.stream` when streaming), so neither needs saving.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from robo import atomic, tracking
from robo.errors import RoboError
from robo.policy.config import PolicyConfig, policy_config
from robo.train import checkpoint as ckpt
from robo.train.config import TrainConfig
from robo.train.data import prefetch, read_meta, train_batches, windowed_dataset
from robo.train.ema import EMA
from robo.train.validation import Validator, split_episodes


def lr_factor(step: int, warmup: int, total: int, min_ratio: float) -> float:
    """Factor of the base lr at 0-based step `step`: linear warm-up to 1, then cosine to min_ratio."""
    if step < warmup:
        return (step + 1) / warmup
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    return min_ratio + (1 - min_ratio) * 0.5 * (1 + math.cos(math.pi * progress))


@dataclass
class TrainState:
    """What a resumed run restores: saved as training_state.safetensors + .json in the checkpoint."""

    policy: torch.nn.Module
    optimizer: torch.optim.Optimizer
    ema: EMA | None
    step: int = 0
    curve: list[dict[str, float]] = field(default_factory=list)

    def tensors(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        state = {f"model/{k}": v for k, v in self.policy.state_dict().items()}
        if self.ema is not None:
            state.update({f"ema/{k}": v for k, v in self.ema.shadow.items()})
        optim, groups = ckpt.optimizer_to_tensors(self.optimizer.state_dict())
        state.update(optim)
        state["rng/cpu"] = torch.get_rng_state()
        if torch.cuda.is_available():
            state["rng/cuda"] = torch.cuda.get_rng_state()
        return state, {"step": self.step, "param_groups": groups, "curve": self.curve}

    def restore(self, directory: Path, options: TrainConfig, world: int = 1) -> None:
        tensors, meta = ckpt.load_training_state(directory, options.keep_checkpoints)
        if meta.get("batch_size") != options.batch_size:
            raise RoboError(f"{directory}: saved with train.batch_size={meta.get('batch_size')}, now "
                            f"{options.batch_size}: resume needs the same batch size")
        saved_world = int(meta.get("world", 1))
        if saved_world != world:
            from robo.console import warn

            # each step draws batch_size x world samples: another world size is another data order
            warn(f"{directory}: saved by {saved_world} training process(es), resumed on {world}: the data order "
                 "from here differs from an uninterrupted run's (same world size: the same order)")
        part = {p: {k[len(p):]: v for k, v in tensors.items() if k.startswith(p)} for p in ("model/", "ema/")}
        self.policy.load_state_dict(part["model/"], strict=True)
        self.optimizer.load_state_dict(ckpt.optimizer_from_tensors(tensors, meta["param_groups"]))
        _match_layouts(self.optimizer)
        if self.ema is not None:
            self.ema.load(part["ema/"])
        torch.set_rng_state(tensors["rng/cpu"])
        if torch.cuda.is_available() and "rng/cuda" in tensors:
            torch.cuda.set_rng_state(tensors["rng/cuda"])
        self.step, self.curve = int(meta["step"]), list(meta.get("curve", []))


def _match_layouts(optimizer: torch.optim.Optimizer) -> None:
    """Saved moments are contiguous; the fused AdamW pairs elements by memory, so each moment takes
    its parameter's layout (channels-last weights)."""
    for param, state in optimizer.state.items():
        for key, value in state.items():
            if torch.is_tensor(value) and value.shape == param.shape and value.stride() != param.stride():
                state[key] = torch.empty_like(param, dtype=value.dtype).copy_(value)


class Meter:
    """Loss windows, timing (compute vs. waiting for data) and the loss curve; logs every N steps."""

    def __init__(self, options: TrainConfig, samples_per_step: int, curve: list, end_step: int,
                 reduce: Callable[[torch.Tensor], torch.Tensor] | None = None):
        self.options, self.samples_per_step, self.curve, self.end_step = options, samples_per_step, curve, end_step
        self.reduce = reduce  # DDP: the mean over the ranks, so the curve is the whole batch's loss
        self.losses: list[torch.Tensor] = []
        self.logs: dict[str, list[torch.Tensor]] = {}
        self.window_start = time.perf_counter()
        self.wait = self.total_wait = self.total_time = 0.0
        self.samples = 0
        self.on_log = None  # (step, loss) -> None: the progress bar

    def waited(self, seconds: float) -> None:
        self.wait += seconds

    def step(self, step: int, loss: torch.Tensor, logs: Mapping[str, Any], lr: float) -> None:
        self.losses.append(loss.detach())
        for k, v in logs.items():
            self.logs.setdefault(k, []).append(torch.as_tensor(v))
        if step % self.options.log_every and step < self.end_step:
            return
        now = time.perf_counter()
        elapsed = now - self.window_start
        mean = torch.stack(self.losses).float().mean()
        mean = float(self.reduce(mean) if self.reduce is not None else mean)
        samples = len(self.losses) * self.samples_per_step
        figures = {"loss": mean, "lr": lr, "samples_per_s": samples / max(elapsed, 1e-9),
                   "data_wait_share": self.wait / max(elapsed, 1e-9)}
        figures.update({f"loss_{k}": float(torch.stack(v).float().mean()) for k, v in self.logs.items()})
        tracking.log_metrics(figures, step=step)
        self.curve.append({"step": step, "loss": mean, "lr": lr})
        self.total_wait += self.wait
        self.total_time += elapsed
        self.samples += samples
        self.losses, self.logs, self.wait, self.window_start = [], {}, 0.0, now
        if self.on_log is not None:
            self.on_log(step, mean)


def make_optimizer(policy: torch.nn.Module, options: TrainConfig, lr: float, weight_decay: float,
                   device: torch.device) -> torch.optim.Optimizer:
    # fused: one kernel for all parameters, several times faster than the per-parameter loop; the
    # mixed-precision gradient scaler cannot unscale a fused optimiser's gradients for clipping
    fused = device.type in ("cpu", "cuda") and not str(options.precision).startswith(("16", "bf16-mixed"))
    return torch.optim.AdamW(policy.parameters(), lr=lr, betas=tuple(options.betas), weight_decay=weight_decay,
                             fused=fused or None, foreach=None if fused else True)


def optimizer_step(fabric, module: torch.nn.Module, optimizer: torch.optim.Optimizer, batch, lr: float,
                   grad_clip: float) -> tuple[torch.Tensor, Mapping[str, Any]]:
    """One step at `lr`: the loss, its gradients (clipped to `grad_clip`; 0: not), the update. fit()'s
    loop runs it, and so does benchmarks/train_vs_lerobot.py's model step."""
    for group in optimizer.param_groups:
        group["lr"] = lr
    loss, logs = module(fabric.to_device(batch))
    fabric.backward(loss)
    if grad_clip:
        fabric.clip_gradients(module, optimizer, max_norm=grad_clip)
    optimizer.step()
    optimizer.zero_grad(set_to_none=True)
    return loss, logs


def _quiet_lightning() -> None:
    for name in ("lightning.pytorch", "lightning.fabric", "lightning"):
        logging.getLogger(name).setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", message=".*does not have many workers.*")


def _deterministic(on: bool) -> None:
    # deterministic kernels wherever torch has them, a warning (not a crash) where not
    torch.use_deterministic_algorithms(on, warn_only=True)
    # torch then also fills every new tensor with NaN, so that reading memory no op wrote would show;
    # no kernel here does, and the fills were 4-9% of a CPU step (docs/notes/speed.md)
    torch.utils.deterministic.fill_uninitialized_memory = False
    if on:
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
        torch.backends.cudnn.benchmark = False


def fit(policy: PolicyConfig | Mapping, options: TrainConfig, dataset, *, features: Mapping[str, Any],
        stats: Mapping[str, Any], fps: float, out_dir: str | Path, dataset_info: Mapping[str, Any] | None = None,
        metrics_file: str | Path | None = None, curve_file: str | Path | None = None,
        show_progress: bool = True, val_dataset=None) -> dict[str, Any]:
    """Train on `dataset` (WindowedDataset, or any torch Dataset of LeRobot-style windows) into the
    checkpoint folder `out_dir`, holding its writer lock; returns the summary figures (rank 0;
    other ranks return {}). `val_dataset` (held-out windows) gets a validation loss every
    train.val_every steps."""
    from robo.lock import writer_lock

    rank = int(os.environ.get("RANK", os.environ.get("LOCAL_RANK", "0")) or 0)
    with writer_lock(out_dir, "checkpoint") if rank == 0 else contextlib.nullcontext():
        return _fit(policy, options, dataset, features=features, stats=stats, fps=fps, out_dir=out_dir,
                    dataset_info=dataset_info, metrics_file=metrics_file, curve_file=curve_file,
                    show_progress=show_progress, val_dataset=val_dataset)


def policy_steps(steps: int, pcfg: PolicyConfig) -> int:
    """train.steps scaled by the policy's steps_factor (at least one step)."""
    return max(1, round(steps * pcfg.steps_factor))


def _fit(policy, options: TrainConfig, dataset, *, features, stats, fps, out_dir, dataset_info, metrics_file,
         curve_file, show_progress, val_dataset) -> dict[str, Any]:
    from robo.train import devices

    pcfg, out_dir = policy_config(policy), Path(out_dir)
    options = dataclasses.replace(options, steps=policy_steps(options.steps, pcfg))
    _quiet_lightning()
    if options.threads:
        torch.set_num_threads(options.threads)
    _deterministic(options.deterministic)
    fabric = devices.runtime(options)  # Lightning Fabric, or the same loop without it on one CPU process
    fabric.launch()
    rank, world = fabric.global_rank, fabric.world_size

    torch.manual_seed(options.seed)  # the initial weights: the same on every rank
    model = pcfg.build(features, stats)
    if options.channels_last:  # 4-D weights only (the camera encoders); the optimiser's state follows them
        model = model.to(memory_format=torch.channels_last)
    if options.compile:  # in place: the state dict keeps its names
        model.compile()
    lr = options.lr if options.lr is not None else pcfg.lr
    weight_decay = options.weight_decay if options.weight_decay is not None else pcfg.weight_decay
    optimizer = make_optimizer(model, options, lr, weight_decay, fabric.device)
    state = TrainState(model, optimizer, EMA(model, pcfg.ema_power, pcfg.ema_max_decay) if pcfg.use_ema else None)
    if options.resume:
        state.restore(out_dir, options, world)
        if state.step >= options.steps:
            budget = (f"train.steps={options.steps}" if pcfg.steps_factor == 1 else
                      f"{options.steps} steps (train.steps x policy.steps_factor={pcfg.steps_factor:g})")
            raise RoboError(f"{out_dir} is already at step {state.step} >= {budget}: "
                            "raise train.steps to train further")
    elif rank == 0:
        ckpt.start_fresh(out_dir)
    if rank or not options.resume:  # each rank its own noise (rank 0 keeps the run's seed)
        torch.manual_seed(options.seed + 7919 * rank + (state.step if rank else 0))
    end = min(options.steps, options.stop_after) if options.stop_after else options.steps
    if end <= state.step:
        raise RoboError(f"train.stop_after={options.stop_after} is not after the resumed step {state.step}")

    module, optimizer = fabric.setup(model, optimizer)
    batches = train_batches(dataset, options.loader, batch_size=options.batch_size, seed=options.seed,
                            start_step=state.step, end_step=end, rank=rank, world=world)
    reduce = (lambda t: fabric.all_reduce(t, reduce_op="mean")) if world > 1 else None
    meter = Meter(options, options.batch_size * world, state.curve, end, reduce)
    tracking.log_params({"policy_parameters": sum(p.numel() for p in model.parameters()),
                         "dataset_frames": len(dataset),
                         "val_frames": len(val_dataset) if val_dataset is not None else 0,
                         "loader_mode": "cache" if getattr(dataset, "cached", True) else "stream"})

    validator = None
    if val_dataset is not None and fabric.is_global_zero:  # rank 0 alone: the others wait at its next step
        validator = Validator(val_dataset, options.loader, options.batch_size, options.val_batches)

    def validate() -> None:
        # the weights the checkpoint holds: the average when the policy keeps an EMA
        with state.ema.applied(model) if state.ema is not None else contextlib.nullcontext():
            value = validator.loss(model, fabric.to_device, fabric.device)
        tracking.log_metrics({"val_loss": value}, step=state.step)
        row = state.curve[-1]  # the meter's row of this step (val_every is a multiple of log_every)
        assert row["step"] == state.step, (row, state.step)
        row["val_loss"] = value

    saved = [options.resume]  # a new run's first save replaces a foreign checkpoint, never archives it

    def save() -> None:
        tensors, meta = state.tensors()
        meta.update(seed=options.seed, batch_size=options.batch_size, world=world)
        ckpt.save_checkpoint(out_dir, model, stats=stats, fps=fps, step=state.step,
                             weights=state.ema.weights(model) if state.ema else None, dataset=dict(dataset_info or {}),
                             train=dataclasses.asdict(options), training_state=tensors, training_meta=meta,
                             keep=options.keep_checkpoints, archive=saved[0])
        saved[0] = True

    start = time.perf_counter()
    bar = _progress(show_progress and fabric.is_global_zero, state.step, end, meter)
    with bar:
        module.train()
        for batch in prefetch(batches, meter.waited):
            step_lr = lr * lr_factor(state.step, options.warmup_steps, options.steps, options.min_lr_ratio)
            loss, logs = optimizer_step(fabric, module, optimizer, batch, step_lr, options.grad_clip)
            if state.ema is not None:
                state.ema.update(model, state.step)
            state.step += 1
            meter.step(state.step, loss, logs, step_lr)
            if validator is not None and (state.step % options.val_every == 0 or state.step == end):
                validate()
            if (state.step % options.save_every == 0 or state.step == end) and fabric.is_global_zero:
                save()
    fabric.barrier()
    if not fabric.is_global_zero:
        return {}
    curve = state.curve
    tail = [row["loss"] for row in curve[-5:]]
    figures = {
        "step": end, "final_loss": curve[-1]["loss"] if curve else float("nan"),
        "final_loss_avg5": sum(tail) / max(1, len(tail)), "first_loss": curve[0]["loss"] if curve else float("nan"),
        "samples_per_s": meter.samples / max(meter.total_time, 1e-9),
        "data_wait_share": meter.total_wait / max(meter.total_time, 1e-9),
        "train_wall_s": time.perf_counter() - start, "parameters": sum(p.numel() for p in model.parameters()),
    }
    val = [row for row in curve if "val_loss" in row]
    if val:
        best = min(val, key=lambda row: row["val_loss"])
        figures.update(final_val_loss=val[-1]["val_loss"], best_val_loss=best["val_loss"], best_val_step=best["step"])
    write_outputs(curve, figures, metrics_file, curve_file)
    if end >= options.steps:
        tracking.log_artifacts(out_dir, "checkpoint")
    return figures


class _NoBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _progress(show: bool, start: int, end: int, meter: Meter):
    if not show:
        return _NoBar()
    from robo.console import progress

    bar = progress()
    task = bar.add_task("train", total=end, completed=start)
    meter.on_log = lambda step, loss: bar.update(task, completed=step, description=f"train loss {loss:.4f}")
    return bar


def write_outputs(curve: list[dict], figures: Mapping[str, Any], metrics_file, curve_file) -> None:
    """The DVC metrics JSON and loss-curve TSV (next to the checkpoint folder by default)."""
    if metrics_file:
        atomic.write_json(metrics_file, {k: round(v, 6) if isinstance(v, float) else v for k, v in figures.items()})
    if curve_file:
        rows = ["step\tloss\tlr"] + [f"{r['step']}\t{r['loss']:.6g}\t{r['lr']:.6g}" for r in curve]
        if any("val_loss" in r for r in curve):  # a validated run: a column, empty where none was measured
            rows = [rows[0] + "\tval_loss"] + [row + (f"\t{r['val_loss']:.6g}" if "val_loss" in r else "\t")
                                               for row, r in zip(rows[1:], curve, strict=True)]
        atomic.write_text(curve_file, "\n".join(rows) + "\n")


def train(policy: PolicyConfig, options: TrainConfig, *, dataset: str | Path, checkpoint: str | Path,
          metrics_file: str | Path | None = None, curve_file: str | Path | None = None,
          show_progress: bool = True) -> dict[str, Any]:
    """`robo train`: the dataset folder `dataset` -> the checkpoint folder `checkpoint`."""
    fps, features, stats = read_meta(dataset)
    data = windowed_dataset(dataset, policy.delta_timestamps(fps, features), image_size=policy.image_size(),
                            loader=options.loader)
    val = None
    if options.val_episodes:
        episodes, held_out = split_episodes(data.meta.total_episodes, options.val_episodes)
        data, val = data.subset(episodes), data.subset(held_out)
    return fit(policy, options, data, features=features, stats=stats, fps=fps, out_dir=checkpoint,
               dataset_info=ckpt.dataset_fingerprint(dataset), metrics_file=metrics_file, curve_file=curve_file,
               show_progress=show_progress, val_dataset=val)
