"""`robo eval`: roll a checkpoint out in parallel worker processes and summarise."""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import shutil
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from robo import atomic, tracking
from robo.console import progress
from robo.env.config import TaskConfig
from robo.errors import RoboError
from robo.eval.config import EvalConfig
from robo.eval.metrics import summarize
from robo.robot.config import RobotConfig

PARTS = "rollout-parts"  # each worker's rollouts dataset, merged into paths.rollouts
PARAPHRASE = "paraphrase"  # the family of env.heldout_instructions beside env.heldout_families


def recording_seeds(dataset: Path) -> set[int]:
    """Seeds of the recorded episodes (from the per-episode metadata), if the dataset is there."""
    if not (dataset / "meta" / "info.json").is_file():
        return set()
    from robo.dataset.reader import DatasetMeta

    meta = DatasetMeta(dataset)
    seeds = set()
    for ep in range(meta.total_episodes):
        seed = meta.episode_metadata(ep).get("seed")
        if seed is not None:
            seeds.add(int(seed))
    return seeds


def demo_paths(dataset: Path, limit: int) -> list[np.ndarray]:
    """Hand (x, y) paths of the first `limit` expert episodes, for the overlay picture."""
    if limit <= 0 or not (dataset / "meta" / "info.json").is_file():
        return []
    from robo.dataset.reader import DatasetMeta, load_columns

    meta = DatasetMeta(dataset)
    names = list(meta.features["observation.state"].get("names") or [])
    if "hand_x" not in names or "hand_y" not in names:
        return []
    ix, iy = names.index("hand_x"), names.index("hand_y")
    state = load_columns(meta, ["observation.state"])["observation.state"]
    out = []
    for ep in meta.episodes[:limit]:
        s = state[ep["dataset_from_index"]: ep["dataset_to_index"]]
        out.append(np.stack([s[:, ix], s[:, iy]], 1))
    return out


def recorded_codec(dataset: Path) -> dict[str, Any]:
    """The video codec settings `dataset` was recorded with (robo's own record in meta/info.json)."""
    info_path = dataset / "meta" / "info.json"
    info = json.loads(info_path.read_text()) if info_path.is_file() else {}
    robo = info.get("robo") or {}
    if not {"video_codec", "crf", "gop"} <= set(robo):
        raise RoboError(f"eval.camera_codec: {info_path} records no robo.video_codec/crf/gop (not recorded by robo "
                        f"record): set eval.camera_codec=false")
    return {"codec": str(robo["video_codec"]), "crf": int(robo["crf"]), "gop": int(robo["gop"])}


def evaluate(checkpoint: str | Path, env: TaskConfig, robot: RobotConfig, options: EvalConfig, *,
             dataset: str | Path, calibration_dir: str | Path, out: str | Path,
             seeds: list[int] | None = None, rollouts: str | Path | None = None) -> dict[str, Any]:
    """`robo eval`: roll the policy of `checkpoint` out in task `env`, driving `robot` (calibrated
    under `calibration_dir`) as record does; metrics, episodes and rollouts go to `out`.
    `dataset` is the training data: its recording seeds must not recur. `seeds`, instead of
    eval.seed onward, names the episodes outright, unchecked (benchmarks/training_scenes.py
    replays the training scenes on purpose). With eval.save_dataset the rollouts also go to
    `rollouts` as a LeRobot dataset."""
    ecfg = options
    ckpt, out, dataset = Path(checkpoint), Path(out), Path(dataset)
    if ecfg.save_dataset and rollouts is None:
        raise RoboError("eval.save_dataset=true: give the dataset's folder (paths.rollouts)")
    chosen = seeds is not None
    seeds = [int(s) for s in seeds] if chosen else [int(ecfg.seed) + i for i in range(int(ecfg.episodes))]
    overlap = set() if chosen else recording_seeds(dataset) & set(seeds)
    if overlap:
        raise RoboError(
            f"eval seeds {min(overlap)}..{max(overlap)} were used to record {dataset}: "
            "set eval.seed beyond the recording seeds"
        )
    from robo.env import make_env
    from robo.eval.checks import check_checkpoint, check_task

    config = check_checkpoint(ckpt)  # fail here, with the mismatch named, not inside a worker
    policy_cfg = config.get("policy", {})
    overrides = (("num_inference_steps", "num_inference_steps"), ("temporal_ensemble", "temporal_ensemble_coeff"),
                 ("guidance_scale", "guidance_scale"))
    for key, field in overrides:
        if getattr(ecfg, key) is not None and field not in policy_cfg:
            raise RoboError(f"eval.{key}={getattr(ecfg, key)}: the {policy_cfg.get('name', 'checkpoint')} policy of "
                            f"{ckpt} has no {field}; leave eval.{key}=null")
    if ecfg.rtc and "num_inference_steps" not in policy_cfg:  # the iterative samplers are the guidable ones
        raise RoboError(f"eval.rtc=true: the {policy_cfg.get('name', 'checkpoint')} policy of {ckpt} has no real-time "
                        "chunking (diffusion, flow and vla have); leave eval.rtc=false")
    from robo.robot import make_robot

    probe = make_env(env)
    check_task(config, probe, ckpt)
    ablations = list(ecfg.ablations) if probe.instruction_choices() else []  # nothing to swap or judge
    arm = make_robot(robot, probe, str(calibration_dir))
    arm.connect()
    arm.require_calibration()  # before any worker starts
    arm.disconnect()
    probe.close()
    # Everything goes to a sibling folder swapped in on success: a failed eval leaves the
    # previous evaluation whole (metrics next to their own rollouts), never a mix.
    atomic.clean_siblings(out, "tmp")  # what killed evals left
    final, out = out, atomic.sibling(out, "tmp")
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    try:
        metrics = _run(ckpt, config, env, ecfg, seeds, ablations, dataset, out,
                       {"robot": dataclasses.asdict(robot), "calibration": str(calibration_dir)})
        if ecfg.save_dataset:
            target = Path(str(rollouts))
            if target.resolve().is_relative_to(final.resolve()):  # inside the evaluation: goes with its swap
                target = out / target.resolve().relative_to(final.resolve())
            metrics["rollouts_saved"] = save_rollouts(sorted((out / PARTS).glob("worker-*")), target, ckpt)
            shutil.rmtree(out / PARTS)
            atomic.write_json(out / "metrics.json", metrics)
        atomic.replace_dir(out, final)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    tracking.log_artifacts(final, "eval")
    return {k: v for k, v in metrics.items() if k != "policy"}


def save_rollouts(parts: list[Path], dst: Path, checkpoint: Path) -> int:
    """The workers' rollout datasets, one after the other, as one dataset at `dst` (swapped in whole);
    its meta/robo_edit.json names the checkpoint they came from."""
    from robo.dataset.reader import DatasetMeta
    from robo.edit import RECORD, build
    from robo.lock import writer_lock

    metas = [m for m in (DatasetMeta(p) for p in parts) if m.total_episodes]
    plan = build.Plan(metas, [(s, e) for s, m in enumerate(metas) for e in m.episodes])
    with writer_lock(dst, "dataset"):
        atomic.clean_siblings(dst, "tmp")
        tmp = atomic.sibling(dst, "tmp")
        try:
            build.build(plan, tmp)
            atomic.write_json(tmp / RECORD, {"rollouts_of": str(checkpoint), "episodes": len(plan.picks)})
            atomic.replace_dir(tmp, dst)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return len(plan.picks)


def _run(ckpt: Path, config: dict, env: TaskConfig, ecfg: EvalConfig, seeds: list[int], ablations: list[str],
         dataset: Path, out: Path, robot: dict[str, Any]) -> dict[str, Any]:
    """The rollouts in worker processes, then metrics, episodes and the overlay into `out`.
    Ablation episodes replay the first eval seeds (the same scenes) with the instruction changed."""
    videos = out / "rollouts"
    videos.mkdir()  # even with eval.videos=0: it is a declared DVC output
    todo: list[dict[str, Any]] = []
    # held-out episodes take the held-out phrasings and each family in turn (with families: "paraphrase"
    # names heldout_instructions); without families every one takes heldout_instructions, unnamed
    families = [PARAPHRASE, *env.heldout_families] if env.heldout_families else [None]
    held = 0
    for i, seed in enumerate(seeds):
        video = str(videos / f"episode_{i:03d}_seed{seed}.mp4") if i < ecfg.videos else None
        phrasing = ecfg.instructions if ecfg.instructions != "both" else ("seen", "heldout")[i % 2]
        job = {"seed": seed, "video": video, "phrasing": phrasing}
        if phrasing == "heldout":
            job["family"], held = families[held % len(families)], held + 1
        todo.append(job)
    for kind in ablations:
        todo += [{"seed": seed, "phrasing": "seen", "ablation": kind} for seed in seeds[: ecfg.ablation_episodes]]
    workers = min(int(ecfg.workers), len(todo))
    jobs: list[list[dict[str, Any]]] = [todo[w::workers] for w in range(workers)]
    codec = recorded_codec(dataset) if ecfg.camera_codec and env.cameras else None
    base = {"checkpoint": str(ckpt), "env": dataclasses.asdict(env), "task": env.task, "device": ecfg.device,
            "camera_codec": codec,
            "n_action_steps": ecfg.n_action_steps, "temporal_ensemble": ecfg.temporal_ensemble,
            "num_inference_steps": ecfg.num_inference_steps, "rtc": ecfg.rtc, "guidance_scale": ecfg.guidance_scale,
            "phrasings": {"seen": list(env.instructions), "heldout": list(env.heldout_instructions),
                          **{f"heldout.{k}": list(v) for k, v in env.heldout_families.items()}}, **robot}
    results: list[dict[str, Any]] = []
    from robo.eval.rollout import worker

    # Spawned workers: each gets its own GL context and torch threads (fork would share them).
    with progress() as bar, ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
        task_id = bar.add_task(f"eval {ckpt.name}", total=workers)
        parts = [str(out / PARTS / f"worker-{w}") if ecfg.save_dataset else None for w in range(workers)]
        args = [{**base, "jobs": j, "save_dataset": p} for j, p in zip(jobs, parts, strict=True)]
        for part in pool.map(worker, args):
            results.extend(part)
            bar.advance(task_id)
    results.sort(key=lambda r: (r["ablation"] or "", r["seed"]))
    executions = [r.pop("execution") for r in results]  # the same in every worker: the policy's own
    execution = executions[0]
    inputs = [r.pop("inputs") for r in results]  # the same in every worker, as execution
    metrics = summarize(results)
    metrics["policy"] = str(config["policy"].get("name", ckpt.name))
    # the inference-only settings the rollouts ran with, and which of them eval overrode
    overridden = [k for k, v in (("n_action_steps", ecfg.n_action_steps), ("num_inference_steps",
                  ecfg.num_inference_steps), ("temporal_ensemble_coeff", ecfg.temporal_ensemble),
                  ("guidance_scale", ecfg.guidance_scale), ("rtc", ecfg.rtc or None)) if v is not None]
    metrics["inference"] = {**execution, "overridden": ",".join(overridden)}
    metrics["inputs"] = inputs[0]
    atomic.write_json(out / "metrics.json", metrics)
    atomic.write_text(out / "episodes.jsonl", "".join(
        json.dumps({k: v for k, v in r.items() if k != "hand_path"}) + "\n" for r in results))
    if env.name == "obstacle":
        from robo.eval.plots import overlay_png

        rate = metrics["success_rate"]
        title = f"{ckpt.name}: success {rate:.0%}, collisions {metrics.get('collision_rate', 0):.0%}"
        overlay_png(out / "overlay.png", env, demo_paths(dataset, int(ecfg.overlay_demos)), results, title)
    return metrics
