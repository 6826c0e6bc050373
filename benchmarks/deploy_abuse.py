"""The policy server under hostile load: one well-behaved client at the task's rate, first alone, then
beside 8 hostile connections, each in its own process: random bytes, oversize frames, 64 KiB
instructions (10,000 distinct ones), half-open handshakes, slowloris-style partial frames and a client
flooding valid requests. Prints the good client's round trip (p50 / p95) alone and under attack, the
server's memory growth, whether it survived, and the good client's errors; the median of --repeats.

    python benchmarks/deploy_abuse.py --seconds 20 --repeats 3
    python benchmarks/deploy_abuse.py --policy vla            # the instruction-reading policy

Targets (issue 39): p95 under attack <= 2x alone, RSS growth <= 50 MiB, 0 crashes, 0 good-client errors.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import random
import socket
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

FEATURES = {"observation.state": {"dtype": "float32", "shape": [4], "names": None},
            "action": {"dtype": "float32", "shape": [2], "names": None}}
HOSTILE = ["random", "random", "oversize", "prompts", "prompts", "half_open", "slowloris", "flood"]


def make_checkpoint(folder: Path, policy: str) -> Path:
    """An untrained checkpoint at conf/'s size of `policy` (its weights do not matter to the load)."""
    import numpy as np

    from robo.config import preset
    from robo.train.checkpoint import save_checkpoint

    stats = {k: {"mean": np.zeros(f["shape"]), "std": np.ones(f["shape"]), "min": -np.ones(f["shape"]),
                 "max": np.ones(f["shape"])} for k, f in FEATURES.items()}
    model = preset("policy", policy, cameras=[]).build(FEATURES, stats)
    save_checkpoint(folder, model, stats=stats, fps=30, step=1)
    return folder


def serve(checkpoint: str, ports, max_frame_bytes: int, workers: int) -> None:
    import asyncio

    import torch

    from robo.deploy.server import InferenceService, PolicyServer
    from robo.deploy.workers import WorkerPool

    torch.set_num_threads(1)
    pool = WorkerPool(checkpoint, workers, threads=1) if workers > 1 else None
    server = PolicyServer(InferenceService(checkpoint), "127.0.0.1", 0, max_frame_bytes=max_frame_bytes,
                          workers=pool)

    async def main():
        ready = asyncio.Event()
        task = asyncio.create_task(server.serve(ready))
        await ready.wait()
        ports.put((server.port, pool.pids() if pool else []))
        await task

    asyncio.run(main())


def rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024


def obs(task: str | None = None) -> dict:
    import numpy as np

    out = {"observation.state": np.random.default_rng(0).normal(size=4).astype(np.float32)}
    if task is not None:
        out["task"] = task
    return out


def good_client(port: int, seconds: float, fps: float) -> dict:
    """Requests at the task's rate, each waited for: round-trip times and errors."""
    from robo.deploy.client import PolicyClient

    client = PolicyClient("127.0.0.1", port, timeout_s=10)
    client.connect()
    client.infer(obs())  # warm
    rtts, errors, period = [], 0, 1.0 / fps
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        t0 = time.monotonic()
        try:
            client.infer(obs(), timeout_s=10)
            rtts.append((time.monotonic() - t0) * 1000)
        except Exception:  # noqa: BLE001 - counted: the target is none
            errors += 1
            client.close()
            client.connect()
        time.sleep(max(0.0, period - (time.monotonic() - t0)))
    client.close()
    return {"p50": statistics.median(rtts), "p95": statistics.quantiles(rtts, n=20)[18], "n": len(rtts),
            "errors": errors}


def hostile(kind: str, port: int, seconds: float, seed: int, counts) -> None:
    """One hostile connection of `kind`, reopened whenever the server closes it, for `seconds`."""
    from websockets.sync.client import connect

    from robo.deploy import protocol

    # Attackers would run on other machines; here they share the server's cores, so they yield the CPU:
    # what is measured is what handling their traffic costs the server, not what generating it costs.
    os.nice(19)
    rnd = random.Random(seed)
    end = time.monotonic() + seconds
    sent = answered = closed = 0
    prompt = 0
    while time.monotonic() < end:
        try:
            if kind in ("half_open", "slowloris"):
                s = socket.create_connection(("127.0.0.1", port), timeout=15)
                if kind == "half_open":  # a handshake that never finishes
                    s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")
                    s.recv(1)  # until the server gives up on it
                else:  # a real handshake, then a frame that trickles in a byte at a time
                    ws = connect(f"ws://127.0.0.1:{port}", max_size=None, legacy=True)
                    ws.recv()
                    raw = ws.socket
                    raw.sendall(bytes([0x82, 0xFE, 0xFF, 0xFF]))  # binary, 65535 bytes announced (masking off)
                    while time.monotonic() < end:
                        raw.sendall(b"\0")
                        time.sleep(0.5)
                    ws.close()
                sent += 1
                continue
            ws = connect(f"ws://127.0.0.1:{port}", max_size=None, legacy=True, open_timeout=15)
            ws.recv()
            while time.monotonic() < end:
                if kind == "random":
                    frame = rnd.randbytes(rnd.randint(1, 4096))
                elif kind == "oversize":
                    frame = rnd.randbytes(2**21)
                elif kind == "prompts":  # a new 64 KiB instruction every time
                    prompt += 1
                    frame = protocol.pack(obs(f"{prompt:08d}" + "x" * (64 * 1024 - 8)))
                else:  # flood: valid requests, one after another as fast as they are answered
                    frame = protocol.pack(obs())
                ws.send(frame)
                sent += 1
                ws.recv(timeout=15)
                answered += 1
        except Exception:  # noqa: BLE001 - the server closed it (as it should for some): open another
            closed += 1
            time.sleep(0.05)
    counts.put((kind, sent, answered, closed))


def one_run(checkpoint: Path, seconds: float, fps: float, kinds: list[str] = HOSTILE, workers: int = 1) -> dict:
    ctx = mp.get_context("spawn")
    ports = ctx.Queue()
    server = ctx.Process(target=serve, args=(str(checkpoint), ports, 2**20, workers))  # it has children
    server.start()
    port, pids = ports.get(timeout=300)
    pids = [server.pid, *pids]
    try:
        alone = good_client(port, seconds, fps)
        rss0 = sum(rss_mib(p) for p in pids)
        counts = ctx.Queue()
        attackers = [ctx.Process(target=hostile, args=(k, port, seconds + 2, i, counts), daemon=True)
                     for i, k in enumerate(kinds)]
        for a in attackers:
            a.start()
        time.sleep(2)  # the attack running before the good client measures
        attacked = good_client(port, seconds, fps)
        for a in attackers:
            a.join(30)
        traffic = {}
        while not counts.empty():
            kind, sent, answered, closed = counts.get()
            t = traffic.setdefault(kind, [0, 0, 0])
            t[0], t[1], t[2] = t[0] + sent, t[1] + answered, t[2] + closed
        alive = server.is_alive()
        rss1 = sum(rss_mib(p) for p in pids) if alive else float("nan")
    finally:
        server.kill()
        server.join()
    return {"alone": alone, "attacked": attacked, "ratio_p95": attacked["p95"] / alone["p95"],
            "rss_growth_mib": rss1 - rss0, "server_alive": alive,
            "good_errors": alone["errors"] + attacked["errors"], "hostile": traffic}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="the good client's measurement, alone and attacked")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fps", type=float, default=30.0, help="the good client's request rate (obstacle's)")
    ap.add_argument("--policy", default="diffusion")
    ap.add_argument("--hostile", nargs="*", default=HOSTILE, choices=sorted(set(HOSTILE)),
                    help="the hostile connections (default: all 8); e.g. --hostile flood to isolate one")
    ap.add_argument("--workers", type=int, default=1, help="deploy.workers: inference processes (1: a thread)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = make_checkpoint(Path(tmp) / "ckpt", args.policy)
        runs = [one_run(ckpt, args.seconds, args.fps, args.hostile, args.workers) for _ in range(args.repeats)]
    med = {k: statistics.median(r[k] for r in runs) for k in ("ratio_p95", "rss_growth_mib")}
    for key in ("alone", "attacked"):
        med[key] = {m: statistics.median(r[key][m] for r in runs) for m in ("p50", "p95", "n")}
    print(f"policy {args.policy}, {args.workers} inference worker(s), {args.repeats} runs of {args.seconds:.0f} s, "
          f"good client at {args.fps:.0f} Hz, "
          f"{len(args.hostile)} hostile connections ({', '.join(sorted(set(args.hostile)))})")
    print("| | p50 round trip | p95 round trip | requests |")
    print("|---|---:|---:|---:|")
    for key in ("alone", "attacked"):
        print(f"| {key} | {med[key]['p50']:.1f} ms | {med[key]['p95']:.1f} ms | {med[key]['n']:.0f} |")
    ratios = ", ".join(f"{r['ratio_p95']:.2f}" for r in runs)
    growth = ", ".join(f"{r['rss_growth_mib']:.1f}" for r in runs)
    print(f"p95 attacked / alone: {med['ratio_p95']:.2f} (runs: {ratios})")
    print(f"server RSS growth: {med['rss_growth_mib']:.1f} MiB (runs: {growth})")
    print(f"server crashes: {sum(not r['server_alive'] for r in runs)}; good-client errors: "
          f"{sum(r['good_errors'] for r in runs)}")
    print("hostile traffic (sent / answered with an error frame / connections closed), first run: "
          + json.dumps(runs[0]["hostile"]))
    if args.json:
        args.json.write_text(json.dumps({"runs": runs, "median": med}, indent=1))


if __name__ == "__main__":
    main()
