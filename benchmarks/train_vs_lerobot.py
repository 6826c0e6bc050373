"""Training throughput, robo against LeRobot 0.4 at matching model sizes, on the same robo dataset,
side by side in one run.

    .venv/bin/python benchmarks/train_vs_lerobot.py --lerobot-python /tmp/lrvenv/bin/python \
        [--tasks obstacle pick_place] [--policies act diffusion] [--steps 40] [--runs 3] [--threads 2] \
        [--out reports/train-vs-lerobot/cpu.json]

The datasets are recorded first with robo's own CLI (`robo calibrate`, `robo record`): obstacle, state
only (the default pipeline's task), and pick_place with both 96x96 cameras (its CPU preset); or
--root-obstacle/--root-pick-place name existing ones. Every (task, policy, tool, run) trains in a
process of its own: robo through `robo.train.trainer.fit`, the loop `robo train` runs, on its own
loader; LeRobot through its own `LeRobotDataset` (PyAV), `make_pre_post_processors` and the body of
`lerobot_train.update_policy` (forward, backward, clip at 10, optimiser step), from a venv where
`lerobot` is importable (`python -m venv /tmp/lrvenv && /tmp/lrvenv/bin/pip install lerobot==0.4.4
pyserial`). Both use the policy's preset sizes and batch; LeRobot's camera encoders exist only as
torchvision ResNets, so with cameras robo's encoder is set to ResNet-18's shape too (widths 64-512,
two blocks a stage; frozen batch norm for ACT, group norm for diffusion, as LeRobot's), and the parameter
counts are printed beside the figures. LeRobot's ACT and diffusion need an image or an environment
state: on the state-only task the state goes in as `observation.environment_state` (ACT: one token,
as robo's; diffusion: the state as well, which widens only its conditioning input).

Figures per cell, median of --runs runs: samples/s over the steps after the first --warmup (the
loader included), s/step, a model step alone on one batch already in memory, the loader's set-up
time and the process's peak RSS (LeRobot's loader workers: their largest, added).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]
TASKS = {"obstacle": [], "pick_place": ["+experiment=pick_place_cpu"]}
RESNET18 = {"channels": [64, 128, 256, 512], "blocks": 2}


def rss_mib() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return (own + children) / 1024


def robo_overrides(task: str, policy: str) -> list[str]:
    out = list(TASKS[task])
    if task != "obstacle":  # cameras: robo's encoder in ResNet-18's shape, LeRobot's smallest
        norm = "frozen" if policy == "act" else "group"  # LeRobot's: FrozenBatchNorm2d in ACT, GroupNorm in diffusion
        chans = ",".join(map(str, RESNET18["channels"]))
        out += [f"policies.{policy}.vision.channels=[{chans}]", f"policies.{policy}.vision.blocks={RESNET18['blocks']}",
                f"policies.{policy}.vision.norm={norm}"]
    return out


# ---- the robo side (runs in robo's venv) -------------------------------------------------------

def robo_worker(spec: dict) -> dict:
    import dataclasses

    import torch

    from robo import tracking
    from robo.config import compose, typed, validate
    from robo.train.data import read_meta, train_batches, windowed_dataset
    from robo.train.devices import Plain
    from robo.train.trainer import fit, make_optimizer, optimizer_step

    torch.set_num_threads(spec["threads"])
    cfg = validate(compose(robo_overrides(spec["task"], spec["policy"])))
    policy = typed(cfg.policies[spec["policy"]])
    steps, warmup = spec["steps"], spec["warmup"]
    options = dataclasses.replace(typed(cfg.train), steps=warmup + steps, warmup_steps=1, log_every=1,
                                  save_every=10**9, threads=spec["threads"], val_episodes=0)
    fps, features, stats = read_meta(spec["root"])
    start = time.perf_counter()
    data = windowed_dataset(spec["root"], policy.delta_timestamps(fps, features), image_size=policy.image_size(),
                            loader=options.loader)
    setup = time.perf_counter() - start
    rates: list[float] = []  # the trainer's own meter, one figure a step (log_every=1)
    tracking.log_metrics = lambda figures, step=None: rates.append(figures["samples_per_s"])
    with tempfile.TemporaryDirectory() as tmp:
        figures = fit(policy, options, data, features=features, stats=stats, fps=fps, out_dir=Path(tmp) / "ckpt",
                      show_progress=False)
    timed = rates[warmup:]
    per_step = [options.batch_size / r for r in timed]

    # one model step on a batch in memory: fit()'s own step (optimizer_step) without the loader
    torch.manual_seed(0)
    model = policy.build(features, stats)
    if options.channels_last:  # as fit() lays it out
        model = model.to(memory_format=torch.channels_last)
    optimizer = make_optimizer(model, options, policy.lr, policy.weight_decay, torch.device("cpu"))
    batch = next(iter(train_batches(data, options.loader, batch_size=options.batch_size, seed=0, start_step=0,
                                    end_step=1, rank=0, world=1)))
    model.train()

    def step() -> None:
        optimizer_step(Plain(), model, optimizer, batch, policy.lr, options.grad_clip)

    return {"params": figures["parameters"], "batch": options.batch_size, "setup_s": setup,
            **rates_of(per_step, options.batch_size), "model_step_s": timed_steps(step, spec["model_steps"]),
            "rss_mib": rss_mib(), "torch": torch.__version__, "sizes": _sizes(policy)}


def rates_of(per_step: list[float], batch: int) -> dict:
    return {"s_per_step": sum(per_step) / len(per_step), "samples_per_s": batch * len(per_step) / sum(per_step)}


def _sizes(policy) -> dict:
    import dataclasses

    keep = ("n_obs_steps", "horizon", "n_action_steps", "dim_model", "n_heads", "dim_feedforward", "n_encoder_layers",
            "n_decoder_layers", "n_vae_encoder_layers", "latent_dim", "down_dims", "kernel_size", "n_groups",
            "time_embed_dim", "num_train_timesteps")
    out = {k: v for k, v in dataclasses.asdict(policy).items() if k in keep}
    out["vision"] = {k: policy.vision.__dict__[k] for k in ("channels", "blocks", "norm", "keypoints")}
    return out


def timed_steps(step, n: int) -> float:
    step()  # the first step allocates
    times = []
    for _ in range(n):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


# ---- the LeRobot side (runs in a venv with lerobot 0.4) ---------------------------------------

def lerobot_config(policy: str, sizes: dict, features: dict, batch_keys: dict):
    from lerobot.configs.types import FeatureType, PolicyFeature

    inputs = {k: f for k, f in features.items() if f.type is not FeatureType.ACTION}
    outputs = {k: f for k, f in features.items() if f.type is FeatureType.ACTION}
    cameras = [k for k, f in inputs.items() if f.type is FeatureType.VISUAL]
    if not cameras:  # state only: LeRobot needs an image or an environment state
        state = inputs["observation.state"]
        inputs["observation.environment_state"] = PolicyFeature(type=FeatureType.ENV, shape=state.shape)
        batch_keys["observation.environment_state"] = "observation.state"
        if policy == "act":
            del inputs["observation.state"]
    common = dict(input_features=inputs, output_features=outputs, device="cpu", n_obs_steps=sizes["n_obs_steps"],
                  n_action_steps=sizes["n_action_steps"], pretrained_backbone_weights=None, vision_backbone="resnet18")
    if policy == "act":
        from lerobot.policies.act.configuration_act import ACTConfig

        return ACTConfig(chunk_size=sizes["horizon"], dim_model=sizes["dim_model"], n_heads=sizes["n_heads"],
                         dim_feedforward=sizes["dim_feedforward"], n_encoder_layers=sizes["n_encoder_layers"],
                         n_decoder_layers=sizes["n_decoder_layers"], n_vae_encoder_layers=sizes["n_vae_encoder_layers"],
                         latent_dim=sizes["latent_dim"], dropout=0.0, use_vae=True, kl_weight=10.0, **common)
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

    return DiffusionConfig(horizon=sizes["horizon"], down_dims=tuple(sizes["down_dims"]),
                           kernel_size=sizes["kernel_size"], n_groups=sizes["n_groups"],
                           diffusion_step_embed_dim=sizes["time_embed_dim"],
                           num_train_timesteps=sizes["num_train_timesteps"], prediction_type="sample", clip_sample=True,
                           spatial_softmax_num_keypoints=sizes["vision"]["keypoints"], crop_shape=None,
                           use_group_norm=True, drop_n_last_frames=max(0, sizes["horizon"] - sizes["n_action_steps"]
                                                                      - sizes["n_obs_steps"] + 1), **common)


def lerobot_worker(spec: dict) -> dict:
    import torch
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.datasets.sampler import EpisodeAwareSampler
    from lerobot.datasets.utils import dataset_to_policy_features
    from lerobot.policies.factory import make_pre_post_processors

    torch.set_num_threads(spec["threads"])
    torch.manual_seed(0)
    meta = LeRobotDatasetMetadata("local/bench", root=spec["root"])
    keys: dict[str, str] = {}  # batch key -> the dataset key it copies
    cfg = lerobot_config(spec["policy"], spec["sizes"], dataset_to_policy_features(meta.features), keys)
    if spec["policy"] == "act":
        from lerobot.policies.act.modeling_act import ACTPolicy as Policy
    else:
        from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy as Policy
    stats = {k: dict(v) for k, v in meta.stats.items()}
    for new, old in keys.items():
        stats[new] = stats[old]
    policy = Policy(cfg)
    preprocessor, _ = make_pre_post_processors(cfg, dataset_stats=stats)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    start = time.perf_counter()
    dataset = LeRobotDataset("local/bench", root=spec["root"], delta_timestamps=resolve_delta_timestamps(cfg, meta),
                             video_backend="pyav")
    sampler = None
    if getattr(cfg, "drop_n_last_frames", 0):  # as lerobot_train does for diffusion
        episodes = dataset.meta.episodes
        sampler = EpisodeAwareSampler(episodes["dataset_from_index"], episodes["dataset_to_index"],
                                      drop_n_last_frames=cfg.drop_n_last_frames, shuffle=True)
    workers = spec["lerobot_workers"]
    loader = torch.utils.data.DataLoader(dataset, batch_size=spec["batch"], shuffle=sampler is None, sampler=sampler,
                                         num_workers=workers, drop_last=False, prefetch_factor=2 if workers else None)
    batches = iter(loader)
    setup = time.perf_counter() - start

    def next_batch():
        nonlocal batches
        try:
            return next(batches)
        except StopIteration:
            batches = iter(loader)
            return next(batches)

    def update(raw) -> None:  # lerobot_train.update_policy's body, without accelerate (fp32 on one CPU process)
        raw = dict(raw)
        for new, old in keys.items():
            raw[new] = raw[old]
        batch = preprocessor(raw)
        policy.train()
        loss, _ = policy.forward(batch)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.get_optimizer_preset().grad_clip_norm)
        optimizer.step()
        optimizer.zero_grad()
        if hasattr(policy, "update"):
            policy.update()
        loss.item()

    per_step = []
    for i in range(spec["warmup"] + spec["steps"]):
        t = time.perf_counter()
        update(next_batch())
        if i >= spec["warmup"]:
            per_step.append(time.perf_counter() - t)
    fixed = next_batch()
    model_step = timed_steps(lambda: update(fixed), spec["model_steps"])
    return {"params": sum(p.numel() for p in policy.parameters()), "batch": spec["batch"], "setup_s": setup,
            **rates_of(per_step, spec["batch"]), "model_step_s": model_step, "rss_mib": rss_mib(),
            "torch": torch.__version__, "lerobot_workers": workers}


# ---- the orchestrator ------------------------------------------------------------------------

def record(task: str, folder: Path, episodes: int) -> Path:
    """A robo dataset of the task, through robo's own CLI."""
    robo = str(Path(sys.executable).with_name("robo"))
    overrides = TASKS[task] + [f"paths.root={folder}", f"paths.reports={folder}/reports", "tracking.enabled=false"]
    for cmd in (["calibrate"], ["record", f"record.episodes={episodes}"]):
        subprocess.run([robo, *cmd, *overrides], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    return folder / "raw"


def run_worker(python: str, spec: dict) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS=str(spec["threads"]), MUJOCO_GL="egl")
    out = subprocess.run([python, str(HERE), "--worker", json.dumps(spec)], capture_output=True, text=True, env=env,
                         cwd=ROOT)
    if out.returncode:
        raise SystemExit(f"{spec['tool']} {spec['task']} {spec['policy']} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def median_of(runs: list[dict]) -> dict:
    keys = ("samples_per_s", "s_per_step", "model_step_s", "setup_s", "rss_mib")
    out = {k: statistics.median(r[k] for r in runs) for k in keys}
    out.update(params=runs[0]["params"], batch=runs[0]["batch"], torch=runs[0]["torch"],
               runs=[{k: round(r[k], 4) for k in keys} for r in runs])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--lerobot-python", required="--worker" not in sys.argv, help="python of a venv with lerobot 0.4")
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    ap.add_argument("--policies", nargs="+", default=["act", "diffusion"], choices=["act", "diffusion"])
    ap.add_argument("--steps", type=int, default=40, help="timed steps a run")
    ap.add_argument("--warmup", type=int, default=5, help="untimed steps first")
    ap.add_argument("--model-steps", type=int, default=10, help="timed model steps on one batch in memory")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--lerobot-workers", type=int, default=2, help="LeRobot's DataLoader workers (one per core)")
    ap.add_argument("--episodes", type=int, default=20, help="episodes recorded per task")
    ap.add_argument("--root-obstacle", type=Path, default=None)
    ap.add_argument("--root-pick-place", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    args = ap.parse_args()
    if args.worker:
        spec = json.loads(args.worker)
        print(json.dumps(robo_worker(spec) if spec["tool"] == "robo" else lerobot_worker(spec)))
        return
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        roots = {"obstacle": args.root_obstacle, "pick_place": args.root_pick_place}
        print(f"threads={args.threads} steps={args.steps} (after {args.warmup}) runs={args.runs} "
              f"lerobot loader workers={args.lerobot_workers}", flush=True)
        header = (f"{'task':<11}{'policy':<10}{'tool':<9}{'params':>8}{'batch':>6}{'samples/s':>10}{'s/step':>8}"
                  f"{'model step s':>13}{'setup s':>8}{'peak RSS MiB':>13}{'robo x':>8}")
        for task in args.tasks:
            root = roots[task] or record(task, Path(tmp) / task, args.episodes)
            for policy in args.policies:
                base = dict(task=task, policy=policy, root=str(root), threads=args.threads, steps=args.steps,
                            warmup=args.warmup, model_steps=args.model_steps, lerobot_workers=args.lerobot_workers)
                robo_runs, lr_runs = [], []
                for _ in range(args.runs):  # alternated, so drift on a shared machine hits both alike
                    robo_runs.append(run_worker(sys.executable, dict(base, tool="robo")))
                    same = dict(batch=robo_runs[0]["batch"], sizes=robo_runs[0]["sizes"])
                    lr_runs.append(run_worker(args.lerobot_python, dict(base, tool="lerobot", **same)))
                cell = {"task": task, "policy": policy, "sizes": robo_runs[0]["sizes"],
                        "robo": median_of(robo_runs), "lerobot": median_of(lr_runs)}
                cell["ratio_samples_per_s"] = cell["robo"]["samples_per_s"] / cell["lerobot"]["samples_per_s"]
                cell["ratio_model_step"] = cell["lerobot"]["model_step_s"] / cell["robo"]["model_step_s"]
                results.append(cell)
                print(header if len(results) == 1 else "", end="\n" if len(results) == 1 else "")
                for tool in ("robo", "lerobot"):
                    r = cell[tool]
                    ratio = f"{cell['ratio_samples_per_s']:.2f}" if tool == "robo" else ""
                    print(f"{task:<11}{policy:<10}{tool:<9}{r['params'] / 1e6:>7.2f}M{r['batch']:>6}"
                          f"{r['samples_per_s']:>10.1f}{r['s_per_step']:>8.3f}{r['model_step_s']:>13.3f}"
                          f"{r['setup_s']:>8.1f}{r['rss_mib']:>13.0f}{ratio:>8}", flush=True)
                print(f"{'':<30}model step alone: robo {cell['ratio_model_step']:.2f}x LeRobot's speed", flush=True)
    if args.out:
        sys.path.insert(0, str(ROOT))
        from robo import atomic

        atomic.write_json(args.out, {"command": " ".join(["python", "benchmarks/train_vs_lerobot.py", *sys.argv[1:]]),
                                     "threads": args.threads, "steps": args.steps, "warmup": args.warmup,
                                     "runs": args.runs, "cells": results})


if __name__ == "__main__":
    main()
