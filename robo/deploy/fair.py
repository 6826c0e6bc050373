"""Who the inference workers serve next: the waiting request whose connection has had the least of
them lately, not the oldest (start-time fair queueing). A client flooding valid requests then takes
only the time the others leave idle, and a client at the task's rate waits at most for a request
already running, whatever the others send.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any


class FairScheduler:
    """Runs `work(item)` on `pool`, `slots` at a time, in start-tag order over connections."""

    def __init__(self, pool: Executor, work: Callable[[Any], Any], slots: int = 1):
        self.pool, self.work, self.slots = pool, work, slots
        self.virtual = 0.0  # the start tag of the request started last (the queue's virtual clock)
        self.finish: dict[int, float] = {}  # connection -> the finish tag of its last request
        self.waiting: dict[int, tuple[float, int, Any, asyncio.Future]] = {}
        self.active = 0
        self.tasks: set[asyncio.Task] = set()  # held, so the loop does not drop a running one
        self.order = 0

    async def submit(self, conn: int, item: Any) -> Any:
        """`work(item)`'s result, when `conn`'s turn comes (a connection has one request waiting at most)."""
        if conn in self.waiting:
            raise RuntimeError(f"connection {conn} already has a request waiting")
        future = asyncio.get_running_loop().create_future()
        self.order += 1
        self.waiting[conn] = (max(self.virtual, self.finish.get(conn, 0.0)), self.order, item, future)
        self._dispatch()
        return await future

    def forget(self, conn: int) -> None:
        """A closed connection's tags."""
        self.finish.pop(conn, None)

    def _dispatch(self) -> None:
        while self.waiting and self.active < self.slots:
            # the least start tag; of equal ones, the connection that has had less, then the first to come
            conn = min(self.waiting, key=lambda c: (self.waiting[c][0], self.finish.get(c, 0.0), self.waiting[c][1]))
            start, _, item, future = self.waiting.pop(conn)
            self.virtual = start
            self.active += 1
            task = asyncio.ensure_future(self._run(conn, start, item, future))
            self.tasks.add(task)
            task.add_done_callback(self.tasks.discard)

    async def _run(self, conn: int, start: float, item: Any, future: asyncio.Future) -> None:
        t0 = time.perf_counter()
        try:
            result = await asyncio.get_running_loop().run_in_executor(self.pool, self.work, item)
        except Exception as exc:  # noqa: BLE001 - the request's own failure, handed to its connection
            future.done() or future.set_exception(exc)
        else:
            future.done() or future.set_result(result)
        finally:
            # what it cost is known only now: the connection's next request starts after it
            self.finish[conn] = max(self.finish.get(conn, 0.0), start) + time.perf_counter() - t0
            self.active -= 1
            self._dispatch()
