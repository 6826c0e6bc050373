"""Inference in worker processes (`deploy.workers` > 1). Each worker holds its own copy of the policy,
so requests of different connections run at once on separate cores, and the event loop's work (frames,
handshakes, junk) never holds the lock the model's Python code needs. Requests and replies cross the
pipe in the wire format (protocol.pack): nothing is pickled.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading
from typing import Any

from robo.deploy import protocol
from robo.errors import RoboError

START_TIMEOUT_S = 300.0  # a worker loads torch and the checkpoint: slow on a cold disk


def _worker(pipe, checkpoint: str, device: str, seed: int, rtc_guidance: str, threads: int) -> None:
    from robo import startup

    startup.begin()
    import torch

    from robo.deploy.server import InferenceService

    if threads:
        torch.set_num_threads(threads)
    try:
        service = InferenceService(checkpoint, device, seed=seed, rtc_guidance=rtc_guidance)
    except Exception as exc:  # noqa: BLE001 - said to the server, which stops with it
        pipe.send_bytes(protocol.pack({"robo.error": f"{type(exc).__name__}: {exc}"}))
        return
    startup.ready()
    pipe.send_bytes(protocol.pack({"ready": True}))
    while True:
        try:
            frame = pipe.recv_bytes()
        except (EOFError, OSError):  # the server went
            return
        try:
            reply = service.run(protocol.unpack(frame))
        except Exception as exc:  # noqa: BLE001 - this request's failure, not the worker's
            reply = {"robo.error": f"{type(exc).__name__}: {exc}"}
        pipe.send_bytes(protocol.pack(reply))


class WorkerPool:
    """`n` inference processes; `run(checked)` (from any thread) takes a free one, blocking until one is."""

    def __init__(self, checkpoint: str, n: int, device: str = "cpu", seed: int = 0,
                 rtc_guidance: str = "estimate", threads: int = 1):
        self.args = (str(checkpoint), device, seed, rtc_guidance, threads)
        self.free: queue.Queue = queue.Queue()
        self.procs: dict[Any, mp.Process] = {}
        self.lock = threading.Lock()
        self.started = 0
        for _ in range(n):
            self._start()

    def _start(self) -> None:
        ctx = mp.get_context("spawn")  # a fresh interpreter: no state of the server's threads is forked
        parent, child = ctx.Pipe()
        with self.lock:
            self.started += 1
            checkpoint, device, seed, guidance, threads = self.args
            proc = ctx.Process(target=_worker, args=(child, checkpoint, device, seed + self.started, guidance,
                                                     threads), daemon=True, name=f"robo-infer-{self.started}")
        proc.start()
        child.close()
        if not parent.poll(START_TIMEOUT_S):
            proc.kill()
            raise RoboError(f"deploy.workers: a worker did not load {checkpoint} in {START_TIMEOUT_S:.0f} s")
        try:
            hello = protocol.unpack(parent.recv_bytes())
        except EOFError:
            raise RoboError(f"deploy.workers: a worker died loading {checkpoint} (exit {proc.exitcode})") from None
        if "robo.error" in hello:
            raise RoboError(f"deploy.workers: a worker could not load {checkpoint}: {hello['robo.error']}")
        self.procs[parent] = proc
        self.free.put(parent)

    def run(self, checked: dict[str, Any]) -> dict[str, Any]:
        pipe = self.free.get()
        try:
            pipe.send_bytes(protocol.pack(checked))
            reply = protocol.unpack(pipe.recv_bytes())
        except (EOFError, OSError):  # the worker died (killed, out of memory): replace it, fail this request
            self.procs.pop(pipe).join(1)
            self._start()
            raise RuntimeError("an inference worker died; it was restarted") from None
        self.free.put(pipe)
        if "robo.error" in reply:
            raise RuntimeError(reply["robo.error"])
        return reply

    def pids(self) -> list[int]:
        return [p.pid for p in self.procs.values()]

    def close(self) -> None:
        for pipe, proc in list(self.procs.items()):
            pipe.close()
            proc.join(2)
            if proc.is_alive():
                proc.kill()
        self.procs.clear()
