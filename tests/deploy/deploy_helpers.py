"""Helpers of the deploy tests (a module of its own: every test folder has a `conftest`, so
`from conftest import ...` would reach whichever was loaded last)."""

from __future__ import annotations

import asyncio
import threading

import numpy as np
from robo_testing import tiny_policy

OBSTACLE = {"observation.state": {"dtype": "float32", "shape": [4], "names": None},
            "action": {"dtype": "float32", "shape": [2], "names": None}}
CAMERAS = {"observation.state": {"dtype": "float32", "shape": [6], "names": None},
           "action": {"dtype": "float32", "shape": [6], "names": None},
           **{f"observation.images.{c}": {"dtype": "video", "shape": [96, 96, 3], "names": None}
              for c in ("top", "wrist")}}


def stats_for(features: dict) -> dict:
    out = {}
    for key, ft in features.items():
        shape = (3, 1, 1) if key.startswith("observation.images.") else tuple(ft["shape"])
        out[key] = {"mean": np.zeros(shape), "std": np.ones(shape), "min": -np.ones(shape), "max": np.ones(shape)}
    return out


def checkpoint(folder, name: str, features: dict, **values):
    from robo.train.checkpoint import save_checkpoint

    policy = tiny_policy(name, **values).build(features, stats_for(features))
    save_checkpoint(folder, policy, stats=stats_for(features), fps=30, step=1)
    return folder


class Running:
    """A PolicyServer on its own event loop thread (a port picked by the OS)."""

    def __init__(self, checkpoint, port: int = 0, host: str = "127.0.0.1", **kw):
        from robo.deploy.server import InferenceService, PolicyServer

        self.server = PolicyServer(InferenceService(checkpoint), host, port, **kw)
        self.loop = asyncio.new_event_loop()
        ready = threading.Event()

        def main():
            asyncio.set_event_loop(self.loop)
            self.stop = asyncio.Event()
            started = asyncio.Event()

            async def go():
                task = asyncio.ensure_future(self.server.serve(started, self.stop))
                await started.wait()
                ready.set()
                await task

            self.loop.run_until_complete(go())

        self.thread = threading.Thread(target=main, daemon=True)
        self.thread.start()
        assert ready.wait(60), "server did not start"
        self.port = self.server.port

    def close(self):
        self.loop.call_soon_threadsafe(self.stop.set)
        self.thread.join(10)
