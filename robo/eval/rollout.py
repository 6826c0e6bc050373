"""Closed-loop rollouts of a policy in a simulated task, run inside one worker process."""

from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import Any

import numpy as np


def _hand_xy(env: Any, state: np.ndarray) -> list[float] | None:
    names = env.state_names()
    if "hand_x" in names and "hand_y" in names:
        return [float(state[names.index("hand_x")]), float(state[names.index("hand_y")])]
    return None


def timed_chunks(policy: Any) -> list[float]:
    """Time every chunk `policy` predicts (predict_action_chunk, predict_guided); returns the list
    the times go to (ms)."""
    latencies: list[float] = []

    def timed(predict):
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            out = predict(*args, **kwargs)
            latencies.append((time.perf_counter() - t0) * 1000.0)
            return out
        return wrapper

    policy.predict_action_chunk = timed(policy.predict_action_chunk)
    if hasattr(policy, "predict_guided"):  # real-time chunking's chunks (eval.rtc)
        policy.predict_guided = timed(policy.predict_guided)
    return latencies


def instruct(env: Any, obs: dict, info: dict, seed: int, phrasings: list[str]) -> tuple[str, dict[str, Any]]:
    """The instruction of the episode on `seed`: the expert's choices for it (as the recorder's
    expert would make them, e.g. a side) phrased by one of `phrasings`; and those choices."""
    from robo.dataset.instructions import missing_fields, pick, render, template_fields
    from robo.errors import RoboError

    expert = env.expert()
    expert.reset(obs, info, np.random.default_rng(seed))
    fields = {**info.get("episode_metadata", {}), **getattr(expert, "metadata", {})}
    template = pick(phrasings, seed)
    if any(f.startswith("other_") for f in template_fields(template)):  # e.g. a cube named not to be moved
        rng = np.random.default_rng([seed, 11])
        for name, values in env.instruction_choices().items():
            others = [v for v in values if v != fields.get(name)]
            if name in fields and others:
                fields[f"other_{name}"] = others[int(rng.integers(len(others)))]
    missing = missing_fields(template, fields)
    if missing:
        raise RoboError(f"env.instructions {template!r}: no field {missing[0]!r} in the episode's metadata "
                        f"(it has {sorted(fields)})")
    return render(template, fields), fields


def ablate(kind: str, template: str, instructed: dict[str, Any], choices: dict[str, list[str]],
           seed: int) -> tuple[str, dict[str, Any]]:
    """The instruction an ablation gives instead, and what a policy that follows it would do:
    blank -> "" (judged against the real instruction); swap -> the same phrasing naming another
    of the task's choices (another task), which is what the episode is then judged against."""
    from robo.dataset.instructions import render, template_fields

    if kind == "blank":
        return "", instructed
    named = [f for f in template_fields(template) if f in choices]
    if not named:
        raise ValueError(f"no field of {template!r} among the task's instruction choices {sorted(choices)}")
    rng = np.random.default_rng([seed, 7])
    combos = [dict(zip(named, values, strict=True)) for values in itertools.product(*(choices[f] for f in named))]
    others = [c for c in combos if any(c[f] != instructed.get(f) for f in named)]
    swapped = {**instructed, **others[int(rng.integers(len(others)))]}
    return render(template, swapped), swapped


def through_codec(codec: dict[str, Any] | None, fps: int):
    """obs -> obs with every camera frame passed through `codec` (a recording's codec, crf, gop),
    one stream per camera from the episode's first frame, as recording encodes an episode."""
    if codec is None:
        return lambda obs: obs
    from robo.dataset.video import CodecRoundTrip

    streams: dict[str, Any] = {}

    def apply(obs: dict) -> dict:
        out = dict(obs)
        for key, image in obs.items():
            if key.startswith("observation.images."):
                if key not in streams:
                    streams[key] = CodecRoundTrip(image.shape[1], image.shape[0], fps, **codec)
                out[key] = streams[key](image)
        return out

    return apply


def run_episode(robot: Any, policy: Any, seed: int, task: str, latencies: list[float], *,
                video: Path | None = None, phrasings: list[str] | None = None,
                ablation: str | None = None, camera_codec: dict[str, Any] | None = None,
                writer: Any = None) -> dict[str, Any]:
    """One episode of closed-loop control through the robot interface record and deploy use
    (sim: the servo bus, its tick quantisation and calibrated limits), chunks executed
    receding-horizon; its figures and the hand path. `latencies` is the list timed_chunks() fills.
    `ablation` (blank | swap) replaces the instruction as `ablate` says; `camera_codec` (a recording's
    codec settings) passes the policy's camera frames through that codec first. `writer` (a
    DatasetWriter) gets every frame as record's would, observations as recorded (not the codec's)."""
    import torch

    from robo.policy.base import observation_to_batch

    env = robot.env
    info = robot.reset(seed=seed)
    obs = robot.get_observation()
    instructed = None
    if phrasings:
        task, instructed = instruct(env, obs, info, seed, phrasings)
        if ablation:
            from robo.dataset.instructions import pick

            task, instructed = ablate(ablation, pick(phrasings, seed), instructed, env.instruction_choices(), seed)
    policy.reset()
    seen = through_codec(camera_codec, env.fps)
    generator = torch.Generator().manual_seed(seed)
    latencies.clear()
    path = []
    total = 0.0
    frames = []
    done = False
    steps = 0
    while not done:
        xy = _hand_xy(env, obs["observation.state"])
        if xy is not None:
            path.append(xy)
        if video is not None:
            frames.append(env.render())
        action = policy.select_action(observation_to_batch(seen(obs), task=task), generator)
        t = env.sim_time
        sent = robot.send_action(action[0].cpu().numpy())
        if writer is not None:
            writer.add_frame({**obs, "action": sent}, task=task, timestamp=t)
        obs, info = robot.get_observation(), robot.last_info
        total += float(info.get("is_success", False))
        steps += 1
        done = robot.terminated or robot.truncated
    xy = _hand_xy(env, obs["observation.state"])
    if xy is not None:
        path.append(xy)
    if video is not None and frames:
        from robo.dataset.video import EpisodeEncoder

        frames.append(env.render())
        h, w = frames[0].shape[:2]
        enc = EpisodeEncoder(video, w, h, env.fps, codec="h264", crf=23, gop=30)
        for frame in frames:
            enc.encode(frame)
        enc.close()
    followed = realised = wrong_object = None
    if instructed is not None:
        realised = env.realised(path)  # what the policy did of what instructions can ask
        if realised is not None:
            followed = bool(realised) and all(instructed.get(k) == v for k, v in realised.items())
            if "object" in instructed:  # it handled an object, and not the one it was told
                wrong_object = realised.get("object") not in (None, instructed["object"])
    asked = sorted(env.instruction_choices()) if instructed is not None else []
    details = env.episode_details()
    reached_instructed = None  # came down to the named object (grasped or not): tasks with a `reached`
    if instructed is not None and "object" in instructed and "reached" in details:
        reached_instructed = details["reached"] == instructed["object"]
    return {
        "seed": seed,
        "instruction": task,
        "instructed": {k: instructed[k] for k in asked if k in instructed},
        "realised": realised,
        "followed": followed,
        "wrong_object": wrong_object,
        "reached_instructed": reached_instructed,
        "success": bool(info.get("is_success")),
        "failure_mode": None if info.get("is_success") else env.failure_mode(),
        "collision": info.get("collision"),
        "return": total,
        "length": steps,
        "chunk_latency_ms": list(latencies),
        **details,
        "hand_path": path,
    }


def worker(args: dict[str, Any]) -> list[dict[str, Any]]:
    """Entry point of a worker process: load the checkpoint, build the env, run its seeds."""
    from robo import startup

    startup.begin()
    import torch

    from robo.env import make_env
    from robo.eval.checks import load_checked
    from robo.robot import make_robot

    torch.set_num_threads(1)
    env = make_env(args["env"])
    robot = make_robot(args["robot"], env, args["calibration"])
    robot.connect()
    robot.require_calibration()
    policy = load_checked(Path(args["checkpoint"]), env, args["device"])
    # serving-time execution options: receding horizon of n actions, or ACT's temporal ensembling
    policy.set_execution(n_action_steps=args.get("n_action_steps"),
                         temporal_ensemble_coeff=args.get("temporal_ensemble"),
                         num_inference_steps=args.get("num_inference_steps"), rtc=args.get("rtc") or None,
                         guidance_scale=args.get("guidance_scale"))
    startup.ready()
    latencies = timed_chunks(policy)
    writer = _rollout_writer(args, env)
    out = []
    for job in args["jobs"]:
        video = job.get("video")
        family = job.get("family")
        phrasings = args["phrasings"].get(f"heldout.{family}", args["phrasings"][job["phrasing"]])
        record = run_episode(robot, policy, job["seed"], args["task"], latencies,
                             video=Path(video) if video else None, phrasings=phrasings,
                             ablation=job.get("ablation"), camera_codec=args.get("camera_codec"), writer=writer)
        out.append({**record, "phrasing": job["phrasing"], **({"family": family} if family else {}),
                    "ablation": job.get("ablation"),
                    "execution": policy.execution(), "inputs": policy.inputs()})
        if writer is not None:
            writer.save_episode(rollout_metadata(out[-1], args["checkpoint"]))
    if writer is not None:
        writer.close()
    robot.disconnect()
    env.close()
    return out


def _rollout_writer(args: dict[str, Any], env: Any) -> Any:
    """This worker's dataset of its rollouts (eval.save_dataset), or None."""
    if not args.get("save_dataset"):
        return None
    from robo.dataset.writer import DatasetWriter

    codec = args.get("camera_codec") or {"codec": "h264", "crf": 30, "gop": 2}
    return DatasetWriter.create(args["save_dataset"], fps=env.fps, features=env.features, robot_type=env.robot_type,
                                video_codec=codec["codec"], crf=codec["crf"], gop=codec["gop"])


def rollout_metadata(record: dict[str, Any], checkpoint: str) -> dict[str, Any]:
    """What a rollout's episode metadata says of it: the outcome, the instruction, the policy."""
    keys = ("seed", "success", "failure_mode", "collision", "instruction", "instructed", "realised", "followed",
            "wrong_object", "phrasing", "family", "ablation", "length", "return")
    meta = {k: record[k] for k in keys if record.get(k) is not None}
    meta["checkpoint"] = checkpoint
    import json

    return json.loads(json.dumps(meta, default=lambda v: v.item() if hasattr(v, "item") else str(v)))
