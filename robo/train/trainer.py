"""Training a policy on the Lightning Trainer, resumable to the same end point.

Resume equivalence rests on three things saved in the checkpoint and restored before the first
resumed step: the data order (a pure function of seed and step, see ResumableSampler), the
global torch RNG (diffusion noise, flow times, dropout, crops) and the optimiser/EMA state; the
learning-rate schedule is a function of the global step.
"""

from __future__ import annotations

import json
import logging
import math
import time
import warnings
from pathlib import Path
from typing import Any, Mapping

import torch
from torch.utils.data import DataLoader, Dataset

from robo import tracking
from robo.errors import RoboError
from robo.policy.config import PolicyConfig
from robo.train import checkpoint as ckpt
from robo.train.config import TrainConfig
from robo.train.data import ResumableSampler
from robo.train.ema import EMA


def lr_factor(step: int, warmup: int, total: int, min_ratio: float) -> float:
    """Linear warm-up to 1, then cosine decay to min_ratio at `total`."""
    if step < warmup:
        return (step + 1) / warmup
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    return min_ratio + (1 - min_ratio) * 0.5 * (1 + math.cos(math.pi * progress))


def _module_class():
    import lightning as L

    class PolicyModule(L.LightningModule):
        """Wraps a policy: AdamW + warm-up/cosine schedule, EMA, logging, checkpoints."""

        def __init__(self, policy, run: "_Run"):
            super().__init__()
            self.policy = policy
            self.run = run
            self.ema: EMA | None = None

        def training_step(self, batch, batch_idx):
            loss, logs = self.policy.compute_loss(batch)
            self.run.record(loss.detach(), logs)
            return loss

        def configure_optimizers(self):
            r = self.run
            params = list(self.policy.parameters())
            # fused: one kernel for all parameters (CPU and CUDA), several times faster than the loop
            fused = all(p.device.type in ("cpu", "cuda") for p in params)
            # Lightning's mixed-precision plugin cannot clip gradients of a fused optimiser
            fused = fused and "mixed" not in str(r.tcfg.precision) and not str(r.tcfg.precision).startswith("16")
            opt = torch.optim.AdamW(params, lr=r.lr, betas=tuple(r.tcfg.betas), weight_decay=r.weight_decay,
                                    fused=fused or None, foreach=None if fused else True)
            start = r.start_step
            sched = torch.optim.lr_scheduler.LambdaLR(
                opt, lambda i: lr_factor(start + i, r.tcfg.warmup_steps, r.tcfg.steps, r.tcfg.min_lr_ratio))
            if r.resume_state is not None:
                opt.load_state_dict(ckpt.optimizer_from_tensors(*r.resume_state["optim"]))
                for group in opt.param_groups:  # the saved lr is the previous step's; recompute
                    group["initial_lr"] = r.lr
                    group["lr"] = r.lr * lr_factor(start, r.tcfg.warmup_steps, r.tcfg.steps, r.tcfg.min_lr_ratio)
            return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}

        def on_train_start(self):
            r = self.run
            cfg = self.policy.config
            if cfg.use_ema:
                self.ema = EMA(self.policy, cfg.ema_power, cfg.ema_max_decay)
            rank = self.trainer.global_rank
            if r.resume_state is not None:
                if self.ema is not None:
                    self.ema.load(r.resume_state["ema"])
                if rank == 0:
                    torch.set_rng_state(r.resume_state["rng_cpu"])
                    if torch.cuda.is_available() and r.resume_state.get("rng_cuda") is not None:
                        torch.cuda.set_rng_state(r.resume_state["rng_cuda"])
                else:
                    torch.manual_seed(r.tcfg.seed + 7919 * rank + r.start_step)
            else:  # each rank its own noise; rank 0 keeps the run's seed
                torch.manual_seed(r.tcfg.seed + 7919 * rank)
            r.started()

        def on_train_batch_end(self, outputs, batch, batch_idx):
            step = self.run.start_step + self.trainer.global_step  # steps done
            if self.ema is not None:
                self.ema.update(self.policy, step - 1)
            r = self.run  # the lr this step used (the scheduler has already moved on)
            self.run.batch_end(step, r.lr * lr_factor(step - 1, r.tcfg.warmup_steps, r.tcfg.steps, r.tcfg.min_lr_ratio))
            if step % self.run.tcfg.save_every == 0 or step >= self.run.end_step:
                if self.trainer.is_global_zero:
                    self.run.save(self, step)

    return PolicyModule


class TimedLoader:
    """Iterates a DataLoader one batch ahead in a background thread; the time the training loop
    spends blocked waiting for a batch is added to the run's data-wait figure.

    torch releases the GIL inside its kernels, so the next batch is fetched and collated while the
    current step computes, also with num_workers=0. The order of batches is unchanged.
    """

    def __init__(self, loader: DataLoader, run: "_Run", ahead: int = 2):
        self.loader, self.run, self.ahead = loader, run, ahead

    def __len__(self) -> int:
        return len(self.loader)

    def __iter__(self):
        import queue
        import threading

        q: queue.Queue = queue.Queue(maxsize=self.ahead)
        stop = threading.Event()
        done = object()

        def produce():
            try:
                for batch in self.loader:
                    while not stop.is_set():
                        try:
                            q.put(batch, timeout=0.1)
                            break
                        except queue.Full:
                            continue
                    if stop.is_set():
                        return
                q.put(done)
            except BaseException as err:  # re-raised in the training loop
                q.put(err)

        thread = threading.Thread(target=produce, name="robo-prefetch", daemon=True)
        thread.start()
        try:
            while True:
                start = time.perf_counter()
                item = q.get()
                self.run.add_wait(time.perf_counter() - start)
                if item is done:
                    return
                if isinstance(item, BaseException):
                    raise item
                yield item
        finally:
            stop.set()


class _Run:
    """State of one training run outside the LightningModule: timing, curve, checkpoint writing."""

    def __init__(self, policy, pcfg: PolicyConfig, tcfg: TrainConfig, *, stats, fps, out_dir: Path,
                 dataset_info: Mapping[str, Any], start_step: int, end_step: int, resume_state, curve):
        self.policy, self.pcfg, self.tcfg = policy, pcfg, tcfg
        self.stats, self.fps, self.out_dir, self.dataset_info = stats, fps, out_dir, dict(dataset_info)
        self.start_step, self.end_step = start_step, end_step
        self.resume_state = resume_state
        self.lr = tcfg.lr if tcfg.lr is not None else pcfg.lr
        self.weight_decay = tcfg.weight_decay if tcfg.weight_decay is not None else pcfg.weight_decay
        self.curve: list[dict[str, float]] = list(curve)
        self.world = 1
        self._window_loss: list[torch.Tensor] = []
        self._window_logs: dict[str, list[torch.Tensor]] = {}
        self._t_window = None
        self._wait = 0.0
        self._busy = 0.0
        self.total_wait = 0.0
        self.total_time = 0.0
        self.samples = 0
        self.progress = None
        self.task = None

    def started(self):
        self._t_window = time.perf_counter()
        self._wait = 0.0

    def record(self, loss, logs):
        self._window_loss.append(loss)
        for k, v in logs.items():
            self._window_logs.setdefault(k, []).append(torch.as_tensor(v))

    def add_wait(self, seconds: float):
        self._wait += seconds  # fetching and collating a batch (measured around next())

    def batch_end(self, step: int, lr: float):
        now = time.perf_counter()
        self._busy = now - self._t_window - self._wait  # everything else in this window
        if step % self.tcfg.log_every and step < self.end_step:
            return
        n = len(self._window_loss)
        if n == 0:
            return
        loss = float(torch.stack(self._window_loss).float().mean())
        elapsed = now - self._t_window
        samples = n * self.tcfg.batch_size * self.world
        figures = {"loss": loss, "lr": lr, "samples_per_s": samples / max(elapsed, 1e-9),
                   "data_wait_share": self._wait / max(self._wait + self._busy, 1e-9)}
        figures.update({f"loss_{k}": float(torch.stack(v).float().mean()) for k, v in self._window_logs.items()})
        tracking.log_metrics(figures, step=step)
        self.curve.append({"step": step, "loss": loss, "lr": lr})
        self.total_wait += self._wait
        self.total_time += self._wait + self._busy
        self.samples += samples
        self._window_loss, self._window_logs = [], {}
        self._wait = self._busy = 0.0
        self._t_window = now
        if self.progress is not None:
            self.progress.update(self.task, completed=step, description=f"train loss {loss:.4f}")

    def save(self, module, step: int):
        policy = self.policy
        raw = {f"model/{k}": v for k, v in policy.state_dict().items()}
        state = dict(raw)
        if module.ema is not None:
            state.update({f"ema/{k}": v for k, v in module.ema.shadow.items()})
        tensors, groups = ckpt.optimizer_to_tensors(module.trainer.optimizers[0].state_dict())
        state.update(tensors)
        state["rng/cpu"] = torch.get_rng_state()
        if torch.cuda.is_available():
            state["rng/cuda"] = torch.cuda.get_rng_state()
        weights = module.ema.weights(policy) if module.ema is not None else None
        meta = {"step": step, "param_groups": groups, "curve": self.curve, "seed": self.tcfg.seed,
                "batch_size": self.tcfg.batch_size, "world": self.world}
        ckpt.save_checkpoint(self.out_dir, policy, stats=self.stats, fps=self.fps, step=step, weights=weights,
                             dataset=self.dataset_info, train=_plain(self.tcfg),
                             training_state=state, training_meta=meta)


def _plain(cfg: Any) -> dict[str, Any]:
    import dataclasses

    return dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) else dict(cfg)


def _resume_state(out_dir: Path, tcfg: TrainConfig):
    tensors, meta = ckpt.load_training_state(out_dir)
    if meta.get("batch_size") != tcfg.batch_size:
        raise RoboError(f"{out_dir}: saved with train.batch_size={meta.get('batch_size')}, now "
                        f"{tcfg.batch_size}: resume needs the same batch size")
    model = {k[len("model/"):]: v for k, v in tensors.items() if k.startswith("model/")}
    ema = {k[len("ema/"):]: v for k, v in tensors.items() if k.startswith("ema/")}
    optim = {k: v for k, v in tensors.items() if k.startswith("optim/")}
    return {"model": model, "ema": ema, "optim": (optim, meta["param_groups"]), "rng_cpu": tensors["rng/cpu"],
            "rng_cuda": tensors.get("rng/cuda"), "step": int(meta["step"]), "curve": meta.get("curve", [])}


def _devices(value: str):
    value = str(value)
    return int(value) if value.lstrip("-").isdigit() else value


def fit(policy_cfg: Any, train_cfg: Any, dataset: Dataset, *, features: Mapping[str, Any],
        stats: Mapping[str, Any], fps: float, out_dir: str | Path,
        dataset_info: Mapping[str, Any] | None = None, metrics_file: str | Path | None = None,
        curve_file: str | Path | None = None, show_progress: bool = True) -> dict[str, Any]:
    """Train a policy on `dataset` (a torch Dataset of LeRobot-style windows); returns summary figures."""
    import lightning as L

    from robo.policy import make_policy
    from robo.policy.config import policy_config

    pcfg = policy_config(policy_cfg)
    tcfg = train_config(train_cfg)
    out_dir = Path(out_dir)
    if tcfg.threads:
        torch.set_num_threads(tcfg.threads)
    for name in ("lightning.pytorch", "lightning.fabric", "lightning"):
        logging.getLogger(name).setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", message=".*does not have many workers.*")
    warnings.filterwarnings("ignore", message=".*`isinstance.*LeafSpec.*")

    torch.manual_seed(tcfg.seed)  # the initial weights
    policy = make_policy(pcfg, features, stats)
    start_step, resume_state, curve = 0, None, []
    if tcfg.resume:
        resume_state = _resume_state(out_dir, tcfg)
        start_step, curve = resume_state["step"], resume_state["curve"]
        policy.load_state_dict(resume_state["model"], strict=True)
        if start_step >= tcfg.steps:
            raise RoboError(f"{out_dir} is already at step {start_step} >= train.steps={tcfg.steps}: "
                            "raise train.steps to train further")
    end_step = min(tcfg.steps, tcfg.stop_after) if tcfg.stop_after else tcfg.steps
    if end_step <= start_step:
        raise RoboError(f"train.stop_after={tcfg.stop_after} is not after the resumed step {start_step}")

    run = _Run(policy, pcfg, tcfg, stats=stats, fps=fps, out_dir=out_dir, dataset_info=dataset_info or {},
               start_step=start_step, end_step=end_step, resume_state=resume_state, curve=curve)
    sampler = ResumableSampler(len(dataset), tcfg.batch_size, tcfg.seed, start_step, end_step)
    loader = DataLoader(
        dataset, batch_size=tcfg.batch_size, sampler=sampler, num_workers=tcfg.num_workers,
        persistent_workers=tcfg.num_workers > 0, pin_memory=torch.cuda.is_available(),
        generator=torch.Generator().manual_seed(tcfg.seed),  # worker seeds never touch the global RNG
    )
    module = _module_class()(policy, run)
    trainer = L.Trainer(
        max_steps=end_step - start_step, max_epochs=-1, accelerator=tcfg.accelerator,
        devices=_devices(tcfg.devices), strategy=tcfg.strategy, num_nodes=tcfg.num_nodes,
        # "warn": deterministic kernels wherever torch has them, a warning (not a crash) where not
        precision=tcfg.precision, deterministic="warn" if tcfg.deterministic else False,
        gradient_clip_val=tcfg.grad_clip or None, logger=False, enable_checkpointing=False,
        enable_progress_bar=False, enable_model_summary=False, use_distributed_sampler=False,
        num_sanity_val_steps=0, limit_val_batches=0,
    )
    run.world = trainer.world_size
    tracking.log_params({"policy_parameters": sum(p.numel() for p in policy.parameters()),
                         "dataset_frames": len(dataset)})
    start = time.perf_counter()
    if show_progress:
        try:
            from robo.console import progress
        except ImportError:
            progress = None
    if show_progress and progress is not None and trainer.is_global_zero:
        with progress() as p:
            run.progress, run.task = p, p.add_task("train", total=end_step, completed=start_step)
            trainer.fit(module, TimedLoader(loader, run))
    else:
        trainer.fit(module, TimedLoader(loader, run))
    wall = time.perf_counter() - start
    if not trainer.is_global_zero:
        return {}
    final = run.curve[-1]["loss"] if run.curve else float("nan")
    tail = [row["loss"] for row in run.curve[-5:]]
    figures = {
        "step": end_step, "final_loss": final, "final_loss_avg5": sum(tail) / max(1, len(tail)),
        "first_loss": run.curve[0]["loss"] if run.curve else float("nan"),
        "samples_per_s": run.samples / max(run.total_time, 1e-9),
        "data_wait_share": run.total_wait / max(run.total_time, 1e-9), "train_wall_s": wall,
        "parameters": sum(p.numel() for p in policy.parameters()),
    }
    write_outputs(out_dir, run.curve, figures, metrics_file, curve_file)
    if end_step >= tcfg.steps:
        tracking.log_artifacts(out_dir, "checkpoint")
    return figures


def write_outputs(out_dir: Path, curve, figures, metrics_file, curve_file) -> None:
    """The DVC metrics JSON and loss-curve TSV (next to the checkpoint folder by default)."""
    if metrics_file:
        Path(metrics_file).parent.mkdir(parents=True, exist_ok=True)
        Path(metrics_file).write_text(json.dumps({k: round(v, 6) if isinstance(v, float) else v
                                                  for k, v in figures.items()}, indent=2) + "\n")
    if curve_file:
        Path(curve_file).parent.mkdir(parents=True, exist_ok=True)
        rows = ["step\tloss\tlr"] + [f"{r['step']}\t{r['loss']:.6g}\t{r['lr']:.6g}" for r in curve]
        Path(curve_file).write_text("\n".join(rows) + "\n")


def train_config(cfg: Any) -> TrainConfig:
    if isinstance(cfg, TrainConfig):
        return cfg
    if type(cfg).__module__.startswith("omegaconf"):  # a DictConfig: plain containers
        from omegaconf import OmegaConf

        cfg = OmegaConf.to_container(cfg, resolve=True)
    import dataclasses

    names = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(cfg) - names
    if unknown:
        raise RoboError(f"train config has unknown keys {sorted(unknown)}")
    return TrainConfig(**dict(cfg))


def train_stage(cfg: Any) -> dict[str, Any]:
    """`robo train`: the dataset at paths.dataset -> the checkpoint folder at paths.checkpoint."""
    from robo.policy.config import policy_config
    from robo.train.data import read_meta, windowed_dataset

    pcfg = policy_config(cfg.policy)
    tcfg = train_config(cfg.train)
    root = Path(cfg.paths.dataset)
    fps, features, stats = read_meta(root)
    dataset = windowed_dataset(root, pcfg.delta_timestamps(fps, features))
    out = Path(cfg.paths.checkpoint)
    figures = fit(pcfg, tcfg, dataset, features=features, stats=stats, fps=fps, out_dir=out,
                  dataset_info=ckpt.dataset_fingerprint(root),
                  metrics_file=tcfg.metrics_file or f"{out}_metrics.json",
                  curve_file=tcfg.curve_file or f"{out}_loss.tsv")
    return {k: (round(v, 5) if isinstance(v, float) else v) for k, v in figures.items()}
