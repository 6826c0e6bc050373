"""Asynchronous inference under latency: sync, async and async + real-time chunking, in simulation.

    .venv/bin/python benchmarks/deploy_latency.py [--checkpoint data/checkpoints/diffusion]
        [--episodes 10] [--latencies 0 100 300 600] [--out reports/deploy_benchmark]

Runs `robo deploy bench` (the code the DVC stage runs: a server process per injected latency, the
client's control loop at the task's rate driving the calibrated sim robot) on the default
pipeline's checkpoint, then prints the table: task time, idle share (control ticks with no action
to execute, after the first chunk), success, boundary / within-chunk jerk, round trips.

Also measures the transport alone: serialising an observation of 2 x 96x96 RGB + state, the
loopback WebSocket round trip and decoding (an echo server speaking the same protocol), median and
p95 of 500 round trips.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def transport(n: int = 500) -> tuple[float, float, int]:
    """Median and p95 (ms) of pack -> loopback WebSocket -> unpack -> pack -> back -> unpack."""
    from websockets.asyncio.server import serve
    from websockets.sync.client import connect

    from robo.deploy import protocol

    async def echo(ws):
        async for frame in ws:
            request = protocol.unpack(frame)
            await ws.send(protocol.pack({"actions": np.zeros((15, 6), np.float32), "robo.timestep": request["t"]}))

    port, ready = [0], threading.Event()

    def server():
        async def main():
            async with serve(echo, "127.0.0.1", 0, max_size=None, compression=None) as s:
                port[0] = next(iter(s.sockets)).getsockname()[1]
                ready.set()
                await asyncio.Future()

        asyncio.run(main())

    threading.Thread(target=server, daemon=True).start()
    ready.wait(10)
    ws = connect(f"ws://127.0.0.1:{port[0]}", max_size=None, compression=None, legacy=True)
    rng = np.random.default_rng(0)
    obs = {"observation.state": rng.normal(size=6).astype(np.float32),
           "observation.images.top": rng.integers(0, 255, (96, 96, 3), dtype=np.uint8),
           "observation.images.wrist": rng.integers(0, 255, (96, 96, 3), dtype=np.uint8)}
    times = []
    for i in range(n + 20):
        t = time.perf_counter()
        frame = protocol.pack({**obs, "t": i})
        ws.send(frame)
        protocol.unpack(ws.recv())
        if i >= 20:
            times.append((time.perf_counter() - t) * 1000)
    ws.close()
    return float(np.median(times)), float(np.percentile(times, 95)), len(frame)


def inference(checkpoint: str, n: int = 20) -> dict[str, float]:
    """Median ms per chunk on one thread (as the server runs): plain sampling and real-time
    chunking with each guidance (8 queued actions, 3 frozen)."""
    import torch

    from robo.policy.base import observation_to_batch
    from robo.train.checkpoint import load_policy

    torch.set_num_threads(1)
    policy = load_policy(checkpoint)
    window = policy.config.n_obs_steps
    obs = observation_to_batch({k: np.zeros((window, *policy.features[k]["shape"]),
                                            np.uint8 if k.startswith("observation.images.") else np.float32)
                                for k in policy.input_keys})
    prefix = torch.zeros(1, 8, policy.action_dim)
    runs = {"plain": lambda: policy.predict_action_chunk(obs)}
    if hasattr(policy, "predict_guided"):
        for guidance in ("estimate", "gradient"):
            runs[f"rtc {guidance}"] = lambda g=guidance: policy.predict_guided(obs, prefix, 3, guidance=g)
    out = {}
    for name, fn in runs.items():
        times = []
        for _ in range(n + 3):
            t = time.perf_counter()
            fn()
            times.append((time.perf_counter() - t) * 1000)
        out[name] = float(np.median(times[3:]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="data/checkpoints/diffusion")
    ap.add_argument("--calibration", default="data/calibration")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--latencies", type=float, nargs="+", default=[0, 100, 300, 600])
    ap.add_argument("--out", default="reports/deploy_benchmark")
    args = ap.parse_args()
    p50, p95, size = transport()
    print(f"transport: 2 x 96x96 RGB + state ({size / 1024:.0f} KiB a frame), pack + loopback + unpack, "
          f"500 round trips: median {p50:.2f} ms, p95 {p95:.2f} ms (target p95 <= 5 ms)")
    costs = inference(args.checkpoint)
    print("inference per chunk, 1 thread (median of 20): " + ", ".join(f"{k} {v:.1f} ms" for k, v in costs.items()))
    from robo.config import compose, typed, validate
    from robo.console import set_quiet
    from robo.deploy.run import bench

    set_quiet(True)
    latencies = ",".join(map(str, args.latencies))
    cfg = validate(compose([f"deploy.episodes={args.episodes}", f"deploy.latencies_ms=[{latencies}]",
                            "tracking.enabled=false"], root=ROOT))
    bench(args.checkpoint, typed(cfg.env), typed(cfg.robot), typed(cfg.deploy), calibration_dir=args.calibration,
          out=args.out)
    table = json.loads((Path(args.out) / "metrics.json").read_text())
    print(f"{'mode':<10} {'latency':>8} {'success':>8} {'task s':>7} {'idle':>7} {'jerk b/w':>9} {'rtt p50':>8}")
    for row in table.values():
        print(f"{row['mode']:<10} {row['latency_ms']:>6.0f}ms {row['success_rate']:>8.0%} {row['task_time_s']:>7.2f} "
              f"{row['idle_share']:>7.1%} {row['jerk_ratio']:>9.2f} {row.get('rtt_ms_p50', float('nan')):>6.0f}ms")
    print(f"plot: {Path(args.out) / 'latency.png'}")


if __name__ == "__main__":
    main()
