"""`robo deploy serve`: a checkpoint behind a WebSocket, speaking openpi's policy protocol and
robo's asynchronous extension (see protocol.py).

Each connection is its own coroutine; inference runs in one worker thread (the policy serves
one caller at a time), so a slow or malformed client delays only its own replies. Frames are
capped in size, observations checked against the checkpoint's features (keys, dtypes, shapes),
errors answered with a text frame. Bound to 127.0.0.1 unless a token is given; the token is
checked as openpi's clients send it (`Authorization: Api-Key <token>`), in constant time.
"""

from __future__ import annotations

import asyncio
import hmac
import http
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from robo.deploy import protocol
from robo.errors import RoboError

LOOPBACK = ("127.0.0.1", "localhost", "::1")


class InferenceService:
    """The policy of a checkpoint and the checks of what a request may contain."""

    def __init__(self, checkpoint: str | Path, device: str = "cpu", seed: int = 0, rtc_guidance: str = "estimate"):
        import torch

        from robo.train.checkpoint import load_policy, read_config

        self.policy = load_policy(checkpoint, device)
        self.config = read_config(self.policy.checkpoint_path)
        self.generator = torch.Generator().manual_seed(seed)
        self.features = {k: self.policy.features[k] for k in self.policy.input_keys}
        self.rtc = hasattr(self.policy, "predict_guided")
        self.rtc_guidance = rtc_guidance

    def metadata(self) -> dict[str, Any]:
        p = self.policy
        state = {k: {"mean": np.asarray(v[0], np.float32), "scale": np.asarray(v[1], np.float32)}
                 for k, v in p.normalizer.scales(p.state_keys).items()}
        return {"policy": p.config.name, "action_dim": p.action_dim, "chunk_length": p.chunk_length,
                "robo": {"protocol": protocol.PROTOCOL, "fps": float(self.config["fps"]),
                         "n_action_steps": p.config.n_action_steps, "rtc": self.rtc,
                         "n_obs_steps": p.config.n_obs_steps,
                         "features": {k: {"dtype": "uint8" if f["dtype"] == "video" else f["dtype"],
                                          "shape": list(f["shape"])} for k, f in self.features.items()},
                         "state_normalization": state, "step": self.config.get("step")}}

    def check(self, obs: Any) -> dict[str, np.ndarray]:
        """The request's observation, or ProtocolError naming what is wrong."""
        if not isinstance(obs, dict):
            raise protocol.ProtocolError("a request is a map of observation keys to arrays")
        out = {}
        for key, feature in self.features.items():
            if key not in obs:
                raise protocol.ProtocolError(f"missing observation {key!r} (the policy reads {list(self.features)})")
            value = obs[key]
            want = np.dtype("uint8" if feature["dtype"] == "video" else feature["dtype"])
            shape = list(feature["shape"])  # one frame, or the policy's window of frames (oldest first)
            if not isinstance(value, np.ndarray) or value.dtype != want or (
                    list(value.shape) != shape and list(value.shape) != [self.policy.config.n_obs_steps, *shape]):
                got = (f"{value.dtype} {list(value.shape)}" if isinstance(value, np.ndarray)
                       else type(value).__name__)
                n = self.policy.config.n_obs_steps
                window = f" (or a window {[n, *shape]})" if n > 1 else ""
                raise protocol.ProtocolError(f"{key}: expected {want} {shape}{window}, got {got}")
            if want.kind == "f" and not np.isfinite(value).all():
                raise protocol.ProtocolError(f"{key}: not finite")
            out[key] = value
        return out

    def infer(self, request: dict) -> dict[str, Any]:
        import torch

        from robo.policy.base import observation_to_batch

        obs = self.check(request)
        task = request.get("task", request.get("prompt"))
        batch = observation_to_batch(obs, task=str(task) if task is not None else None)
        t0 = time.perf_counter()
        # a client may fix the sampling noise (robo.seed): then the chunk is a function of the
        # observation alone, so chunks requested one after another agree on their mode
        generator = torch.Generator().manual_seed(int(request["robo.seed"])) if "robo.seed" in request \
            else self.generator
        prefix = request.get("robo.prefix")
        if prefix is not None and self.rtc and len(prefix):
            prefix = np.array(prefix, np.float32)  # a writable copy of the frame's bytes
            if prefix.ndim != 2 or prefix.shape[1] != self.policy.action_dim:
                raise protocol.ProtocolError(f"robo.prefix: expected (n, {self.policy.action_dim}) actions")
            delay = int(request.get("robo.delay", len(prefix)))
            chunk = self.policy.predict_guided(batch, torch.from_numpy(prefix[None]), delay, generator,
                                                guidance=self.rtc_guidance)
        else:
            chunk = self.policy.predict_action_chunk(batch, generator)
        reply: dict[str, Any] = {"actions": chunk[0].cpu().numpy().astype(np.float32)}
        if "robo.timestep" in request:
            reply["robo.timestep"] = int(request["robo.timestep"])
            reply["robo.infer_ms"] = (time.perf_counter() - t0) * 1000.0
        if "robo.id" in request:
            reply["robo.id"] = int(request["robo.id"])
        return reply


async def _send(ws, frame: bytes) -> None:
    try:
        await ws.send(frame)
    except Exception:  # noqa: BLE001 - the client left while its reply was on the way
        pass


class PolicyServer:
    def __init__(self, service: InferenceService, host: str = "127.0.0.1", port: int = 8000,
                 token: str | None = None, max_frame_bytes: int = protocol.MAX_FRAME_BYTES,
                 extra_latency_ms: float = 0.0):
        if host not in LOOPBACK and not token:
            raise RoboError(f"deploy.host={host} reaches beyond this machine: set deploy.token (clients send it as "
                            "`Authorization: Api-Key <token>`), or serve on 127.0.0.1")
        self.service, self.host, self.port, self.token = service, host, port, token
        self.max_frame_bytes, self.extra_latency_s = max_frame_bytes, extra_latency_ms / 1000.0
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="robo-infer")
        self.meta = protocol.pack(service.metadata())
        self.served = 0

    def _authorise(self, connection, request):
        if request.path in ("/healthz", "/health"):
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        if self.token:
            sent = request.headers.get("Authorization", "")
            if not hmac.compare_digest(sent.encode(), f"Api-Key {self.token}".encode()):
                return connection.respond(http.HTTPStatus.UNAUTHORIZED, "missing or wrong Api-Key\n")
        return None

    async def _connection(self, ws) -> None:
        loop = asyncio.get_running_loop()
        await ws.send(self.meta)
        async for frame in ws:
            try:
                request = protocol.unpack(frame)
                if not isinstance(request, dict):
                    raise protocol.ProtocolError("a request is a map of observation keys to arrays")
                reply = await loop.run_in_executor(self.pool, self.service.infer, request)
            except protocol.ProtocolError as exc:
                await ws.send(f"error: {exc}")
                continue
            except Exception as exc:  # noqa: BLE001 - one request's failure is that client's error frame
                await ws.send(f"error: inference failed ({type(exc).__name__}: {exc})")
                continue
            if self.extra_latency_s:  # injected network delay: it delays this reply, not the next request
                frame = protocol.pack(reply)
                loop.call_later(self.extra_latency_s, lambda f=frame: asyncio.ensure_future(_send(ws, f)))
            else:
                await ws.send(protocol.pack(reply))
            self.served += 1

    async def serve(self, ready: asyncio.Event | None = None, stop: asyncio.Event | None = None) -> None:
        from websockets.asyncio.server import serve

        async with serve(self._connection, self.host, self.port, max_size=self.max_frame_bytes, compression=None,
                         process_request=self._authorise, max_queue=4, ping_interval=20) as server:
            self.port = next(iter(server.sockets)).getsockname()[1]
            if ready is not None:
                ready.set()
            await (stop.wait() if stop is not None else asyncio.Future())


def serve(checkpoint: str | Path, options) -> dict[str, Any]:
    """`robo deploy serve`: serve the checkpoint until interrupted (Ctrl-C)."""
    from robo.console import console

    service = InferenceService(checkpoint, rtc_guidance=options.rtc_guidance)
    server = PolicyServer(service, options.host, options.port, options.token, int(options.max_frame_mb * 2**20),
                          options.extra_latency_ms)

    async def main() -> None:
        ready = asyncio.Event()
        task = asyncio.create_task(server.serve(ready))
        await ready.wait()
        meta = service.metadata()
        console.print(f"serving {meta['policy']} ({checkpoint}, step {meta['robo']['step']}) at "
                      f"ws://{server.host}:{server.port}; chunk {meta['chunk_length']}, real-time chunking "
                      f"{'yes' if service.rtc else 'no'}; Ctrl-C stops")
        await task

    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
    return {"requests_served": server.served}
