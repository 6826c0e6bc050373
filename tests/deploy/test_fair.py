"""Fair turns at the inference workers, and the worker processes (deploy.workers)."""

from __future__ import annotations

import asyncio
import os
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from deploy_helpers import Running

from robo.deploy.client import PolicyClient, ServerError
from robo.deploy.fair import FairScheduler
from robo.errors import RoboError


def obs(**extra):
    return {"observation.state": np.random.default_rng(0).normal(size=4).astype(np.float32), **extra}


def test_a_connection_that_has_had_less_of_the_thread_goes_before_an_older_request():
    """Two flooders keep a request waiting at all times; a third connection's request is served next,
    not after the flooder's that was waiting before it (first-come order would put it behind)."""
    started = []

    def work(item):
        started.append((item, time.monotonic()))
        time.sleep(0.01)

    async def main():
        fair = FairScheduler(ThreadPoolExecutor(1), work)

        async def flood(conn):
            for _ in range(30):
                await fair.submit(conn, f"flood{conn}")

        flooders = [asyncio.ensure_future(flood(c)) for c in (1, 2)]
        await asyncio.sleep(0.1)  # the flooders have had ~5 turns each
        submitted = time.monotonic()
        await fair.submit(3, "good")
        await asyncio.gather(*flooders)
        return submitted

    submitted = asyncio.run(main())
    good = next(t for item, t in started if item == "good")
    jumped = [item for item, t in started if submitted < t < good]
    # none went before it but the one already handed to the thread when it arrived, which a loaded
    # machine may start a little after (the guarantee: it waits at most for the request running)
    assert len(jumped) <= 1, jumped
    assert sum(item.startswith("flood") for item, t in started if t < submitted) >= 6  # they were flooding


def test_requests_of_different_connections_run_at_once_with_two_slots():
    running, both = [0], threading.Event()
    lock = threading.Lock()

    def work(item):
        with lock:
            running[0] += 1
            if running[0] == 2:
                both.set()
        ok = both.wait(1)  # with one slot the second never starts while the first waits here
        with lock:
            running[0] -= 1
        return ok

    async def main(slots):
        fair = FairScheduler(ThreadPoolExecutor(slots), work, slots)
        return await asyncio.gather(fair.submit(1, "a"), fair.submit(2, "b"))

    assert asyncio.run(main(2)) == [True, True]
    both.clear()
    t0 = time.monotonic()
    assert asyncio.run(main(1)) == [False, False]  # each ran alone, one after the other
    assert time.monotonic() - t0 >= 2


def test_a_connection_keeps_one_request_waiting_at_most():
    async def main():
        fair = FairScheduler(ThreadPoolExecutor(1), lambda item: time.sleep(0.2), 1)
        first = asyncio.ensure_future(fair.submit(1, "a"))
        second = asyncio.ensure_future(fair.submit(1, "b"))  # the first runs: this one waits
        await asyncio.sleep(0.05)
        with pytest.raises(RuntimeError, match="already has a request waiting"):
            await fair.submit(1, "c")
        await asyncio.gather(first, second)

    asyncio.run(main())


@pytest.fixture(scope="module")
def pooled(ckpt):
    from robo.deploy.workers import WorkerPool

    pool = WorkerPool(ckpt["diffusion"], 2, threads=1)
    server = Running(ckpt["diffusion"], workers=pool)
    yield server, pool
    server.close()
    pool.close()


def test_worker_processes_answer_as_the_server_itself_does(pooled, serving):
    server, pool = pooled
    assert len(pool.pids()) == 2 and os.getpid() not in pool.pids()
    window = np.stack([obs()["observation.state"]] * 2)
    request = {"observation.state": window, "robo.timestep": 7, "robo.id": 3, "robo.seed": 11}
    pooled_client, plain = PolicyClient("127.0.0.1", server.port), PolicyClient("127.0.0.1", serving().port)
    pooled_client.connect(), plain.connect()
    a, b = pooled_client.infer(request), plain.infer(request)
    assert np.allclose(a["actions"], b["actions"], atol=1e-6)  # the same seed: the same chunk either way
    assert a["robo.timestep"] == 7 and a["robo.id"] == 3 and a["robo.infer_ms"] > 0
    prefix = np.tile(np.array([[0.3, 1.1]], np.float32), (6, 1))
    rtc = pooled_client.infer({"observation.state": window, "robo.prefix": prefix, "robo.delay": 3})
    assert np.allclose(rtc["actions"][:3], prefix[:3])  # real-time chunking crosses the pipe too


def test_a_killed_worker_fails_one_request_and_is_replaced(pooled):
    server, pool = pooled
    client = PolicyClient("127.0.0.1", server.port)
    client.connect()
    client.infer(obs())
    victim = pool.pids()[0]
    os.kill(victim, signal.SIGKILL)
    time.sleep(0.5)
    errors = 0
    for _ in range(4):  # whichever request meets the dead worker fails; the rest are served
        try:
            assert client.infer(obs(), timeout_s=120)["actions"].shape[1] == 2
        except ServerError as exc:
            assert str(exc) == "error: internal: inference failed (the server's log says why)"
            errors += 1
    assert errors <= 1 and victim not in pool.pids() and len(pool.pids()) == 2


def test_a_worker_that_cannot_load_the_checkpoint_stops_the_server_with_one_line(tmp_path):
    from robo.deploy.workers import WorkerPool

    with pytest.raises(RoboError, match=r"deploy.workers: a worker could not load .*missing"):
        WorkerPool(tmp_path / "missing", 1)
