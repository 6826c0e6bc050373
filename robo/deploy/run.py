"""`robo deploy run` (drive the robot from a running server) and `robo deploy bench` (server and
client in simulation, with injected latency: sync, async and async + real-time chunking)."""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import statistics
from pathlib import Path
from typing import Any

import numpy as np

from robo.deploy.client import Channel, LoopOptions, PolicyClient, boundary_jerk, drive
from robo.deploy.config import DeployConfig
from robo.env.config import TaskConfig
from robo.errors import RoboError
from robo.robot.config import RobotConfig


def _robot(env: TaskConfig, robot: RobotConfig, options: DeployConfig, calibration_dir: str | Path):
    from robo.env import make_env
    from robo.robot import make_robot

    if options.episode_seconds:
        env = dataclasses.replace(env, episode_seconds=options.episode_seconds)
    task = make_env(env)
    arm = make_robot(robot, task, str(calibration_dir))
    arm.connect()
    arm.require_calibration()
    return task, arm


def _check_fit(metadata: dict, task) -> None:
    """The server's policy must read what this robot observes, at its rate."""
    robo = metadata.get("robo", {})
    feats = robo.get("features", {})
    for key, f in feats.items():
        have = task.features.get(key)
        if have is None:
            oracle = (" (the simulator's object poses: serve a checkpoint trained with policy.environment_state=false)"
                      if key in robo.get("requires", []) else "")
            raise RoboError(f"the served policy reads {key!r}, which this robot does not observe{oracle} "
                            f"(it has {sorted(k for k in task.features if k != 'action')})")
        if list(have["shape"]) != list(f["shape"]):
            raise RoboError(f"the served policy reads {key} of shape {f['shape']}, this robot gives {have['shape']}")
    if metadata.get("action_dim") != len(task.joints):
        raise RoboError(f"the served policy sends {metadata.get('action_dim')} actions, this robot has "
                        f"{len(task.joints)} joints")
    if robo.get("fps") and int(robo["fps"]) != int(task.fps):
        raise RoboError(f"the served policy runs at {robo['fps']} fps, this robot at {task.fps}")


def loop_options(options: DeployConfig, fps: float, mode: str | None = None, task: str | None = None) -> LoopOptions:
    mode = mode or ("sync" if options.mode == "sync" else "async_rtc" if options.rtc else "async")
    return LoopOptions(mode="sync" if mode == "sync" else "async", chunk_threshold=options.chunk_threshold,
                       similarity=options.similarity, aggregate=options.aggregate, rtc=mode == "async_rtc",
                       fps=fps, task=task)


def episodes(arm, channel: Channel, metadata: dict, loop: LoopOptions, seeds: list[int], log,
             instruction: str | None = None) -> list[dict]:
    """Drive one episode per seed; their figures. Each is instructed as eval instructs it (the
    task's phrasings, the side the expert would take on that seed) unless `instruction` is given."""
    from robo.eval.rollout import instruct

    out = []
    for seed in seeds:
        info = arm.reset(seed=seed)
        task = instruction or instruct(arm.env, arm.get_observation(), info, seed, list(arm.env.cfg.instructions))[0]
        ep = drive(arm, channel, metadata, dataclasses.replace(loop, seed=seed, task=task), on_hold=log)
        boundary, within = boundary_jerk(ep)
        out.append({"seed": seed, "success": ep.success, "wall_s": ep.wall_s, "idle_share": ep.idle_share,
                    "steps": len(ep.actions), "requests": ep.requests, "jerk_boundary": boundary,
                    "jerk_within": within})
    return out


def run(env: TaskConfig, robot: RobotConfig, options: DeployConfig, *, calibration_dir: str | Path) -> dict[str, Any]:
    """`robo deploy run`: drive `options.episodes` episodes from the server at host:port."""
    from robo.console import console, warn

    task, arm = _robot(env, robot, options, calibration_dir)
    from robo.secrets import read_secret

    client = PolicyClient(options.host, options.port, read_secret(options.token_env, options.token_file,
                                                                   "deploy.token_file"),
                          max_frame_bytes=int(options.max_frame_mb * 2**20), tls_ca_file=options.tls_ca_file)
    try:
        metadata = client.connect()
    except Exception as exc:  # noqa: BLE001 - refused, timed out, bad handshake: one line
        raise RoboError(f"no policy server at {client.uri} ({type(exc).__name__}: {exc}): start one with "
                        "`robo deploy serve paths.checkpoint=...`") from None
    _check_fit(metadata, task)
    channel = Channel(client, deadline_s=options.deadline_ms / 1000, log=warn).start()
    loop = loop_options(options, task.fps)
    results: list[dict] = []
    try:
        results = episodes(arm, channel, metadata, loop, [options.seed + i for i in range(options.episodes)],
                           console.print, options.instruction)
    except KeyboardInterrupt:
        arm.send_action(arm.read_joints())  # the robot first: hold where it is, then the sockets
        warn("interrupted: robot holding position")
        raise
    finally:
        arm.disconnect()
        channel.close()
        task.close()
    return summarise(results, channel) if results else {"episodes": 0}


def summarise(results: list[dict], channel: Channel | None = None) -> dict[str, Any]:
    ratio = [r["jerk_boundary"] / r["jerk_within"] for r in results
             if not math.isnan(r["jerk_boundary"]) and r["jerk_within"] and not math.isnan(r["jerk_within"])]
    out = {"episodes": len(results), "success_rate": float(np.mean([r["success"] for r in results])),
           "task_time_s": float(np.mean([r["wall_s"] for r in results])),
           "idle_share": float(np.mean([r["idle_share"] for r in results])),
           "jerk_ratio": float(np.median(ratio)) if ratio else math.nan}
    if channel is not None and channel.rtts:
        rtts = np.asarray(channel.rtts) * 1000
        out.update(rtt_ms_p50=float(np.percentile(rtts, 50)), rtt_ms_p95=float(np.percentile(rtts, 95)),
                   reconnects=channel.reconnects)
    return out


# ---- the benchmark --------------------------------------------------------------------------------
def _serve_process(checkpoint: str, latency_ms: float, rtc_guidance: str, ports) -> None:
    from robo import startup

    startup.begin()
    import asyncio

    import torch

    from robo.deploy.server import InferenceService, PolicyServer

    torch.set_num_threads(1)
    service = InferenceService(checkpoint, rtc_guidance=rtc_guidance)
    server = PolicyServer(service, "127.0.0.1", 0, extra_latency_ms=latency_ms)
    startup.ready()

    async def main():
        ready = asyncio.Event()
        task = asyncio.create_task(server.serve(ready))
        await ready.wait()
        ports.put(server.port)
        await task

    asyncio.run(main())


def start_server(checkpoint: str | Path, latency_ms: float = 0.0, rtc_guidance: str = "estimate",
                 timeout_s: float = 120.0):
    """A policy server in its own process on a free loopback port: (process, port)."""
    ctx = mp.get_context("spawn")
    ports = ctx.Queue()
    proc = ctx.Process(target=_serve_process, args=(str(checkpoint), latency_ms, rtc_guidance, ports), daemon=True)
    proc.start()
    try:
        return proc, ports.get(timeout=timeout_s)
    except Exception:  # noqa: BLE001 - a server that never came up: stop it, say so
        proc.kill()
        raise RoboError(f"the policy server for {checkpoint} did not start within {timeout_s:.0f} s") from None


def bench(checkpoint: str | Path, env: TaskConfig, robot: RobotConfig, options: DeployConfig, *,
          calibration_dir: str | Path, out: str | Path) -> dict[str, Any]:
    """`robo deploy bench`: for each injected latency, a server process and, for each mode, the
    same seeded episodes through the client loop; metrics.json, episodes.jsonl and a plot in `out`."""
    from robo import atomic, tracking
    from robo.console import console, warn

    out = Path(out)
    task, arm = _robot(env, robot, options, calibration_dir)
    seeds = [options.seed + i for i in range(options.episodes)]
    table: dict[str, dict[str, Any]] = {}
    rows: list[dict] = []
    try:
        for latency in options.latencies_ms:
            proc, port = start_server(checkpoint, latency, options.rtc_guidance)
            try:
                for mode in options.modes:
                    client = PolicyClient("127.0.0.1", port)
                    metadata = client.connect()
                    _check_fit(metadata, task)
                    if mode == "async_rtc" and not metadata["robo"].get("rtc"):
                        warn(f"{metadata.get('policy')} has no real-time chunking: async_rtc skipped")
                        client.close()
                        continue
                    channel = Channel(client, deadline_s=max(options.deadline_ms, 3 * latency) / 1000,
                                      log=warn).start()
                    try:
                        results = episodes(arm, channel, metadata, loop_options(options, task.fps, mode),
                                           seeds, lambda _: None, options.instruction)
                    finally:
                        channel.close()
                    name = f"{mode}@{latency:g}ms"
                    table[name] = {"mode": mode, "latency_ms": latency, **summarise(results, channel)}
                    rows += [{"mode": mode, "latency_ms": latency, **r} for r in results]
                    console.print(f"{name}: success {table[name]['success_rate']:.0%}, task "
                                  f"{table[name]['task_time_s']:.2f} s, idle {table[name]['idle_share']:.1%}, "
                                  f"jerk ratio {table[name]['jerk_ratio']:.2f}")
            finally:
                proc.kill()
                proc.join()
    finally:
        arm.disconnect()
        task.close()
    atomic.write_json(out / "metrics.json", table)
    atomic.write_text(out / "episodes.jsonl", "".join(__import__("json").dumps(r) + "\n" for r in rows))
    plot(table, out / "latency.png")
    tracking.log_metrics({f"{name}/{k}": v for name, row in table.items() for k, v in row.items()
                          if isinstance(v, float) and not math.isnan(v)})
    tracking.log_artifacts(out, "deploy")
    figures = {}
    for name, row in table.items():
        figures[f"{name}.idle_share"] = round(row["idle_share"], 4)
        figures[f"{name}.task_time_s"] = round(row["task_time_s"], 3)
    return figures


def plot(table: dict[str, dict], path: Path) -> None:
    """Idle share and task time against the injected latency, one line per mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for mode in dict.fromkeys(r["mode"] for r in table.values()):
        mine = sorted((r for r in table.values() if r["mode"] == mode), key=lambda r: r["latency_ms"])
        x = [r["latency_ms"] for r in mine]
        axes[0].plot(x, [100 * r["idle_share"] for r in mine], marker="o", label=mode)
        axes[1].plot(x, [r["task_time_s"] for r in mine], marker="o", label=mode)
    axes[0].set(xlabel="injected latency (ms)", ylabel="idle control steps (%)")
    axes[1].set(xlabel="injected latency (ms)", ylabel="task time (s)")
    axes[1].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    from robo import atomic

    with atomic.writing(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan
