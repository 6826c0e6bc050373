"""`robo deploy serve`: a checkpoint behind a WebSocket, speaking openpi's policy protocol and
robo's asynchronous extension (see protocol.py).

Each connection is its own coroutine and handles one request at a time: it reads a frame, checks it
in the event loop (sizes, keys, dtypes, shapes, the instruction's length, every robo.* field), then
hands it to the one inference thread, which serves next the connection that has had the least of it
lately (fair.py): a client flooding valid requests takes only the time the others leave idle. Each
bad frame is answered with an `error: <code>: <message>` frame (what went wrong inside goes to the
server's log) and makes that connection wait before its next frame is read, doubling per bad frame in
a row, so junk costs the event loop little. Frames are capped in size, connections in number
(`max_connections`).
Bound to 127.0.0.1 unless a token is given; the token is checked as openpi's clients send it
(`Authorization: Api-Key <token>`), in constant time; with a certificate the server speaks wss://.
"""

from __future__ import annotations

import asyncio
import hmac
import http
import os
import ssl
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from websockets.exceptions import ConnectionClosed

from robo.dataset.features import ENV_STATE
from robo.deploy import protocol
from robo.deploy.fair import FairScheduler
from robo.errors import RoboError

LOOPBACK = ("127.0.0.1", "localhost", "::1")
MAX_STRIKES = 16  # error frames in a row before the server closes that connection (1008)
BACKOFF_S, BACKOFF_MAX_S = 0.002, 0.1  # the wait after the first bad frame in a row, and the most
INT_FIELDS = ("robo.timestep", "robo.id", "robo.seed")


class InferenceService:
    """The policy of a checkpoint and the checks of what a request may contain."""

    def __init__(self, checkpoint: str | Path, device: str = "cpu", seed: int = 0, rtc_guidance: str = "estimate",
                 max_instruction_chars: int = 1000):
        import torch

        from robo.train.checkpoint import load_policy, read_config

        self.max_instruction_chars = max_instruction_chars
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
                         "state_normalization": state, "step": self.config.get("step"),
                         "requires": self.requires()}}

    def requires(self) -> list[str]:
        """What the robot must send beyond its sensors: the simulator's object poses, for a policy
        trained with policy.environment_state (an oracle: a real robot has no such reading)."""
        return [k for k in self.policy.state_keys if k == ENV_STATE]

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

    def validate(self, request: Any) -> dict[str, Any]:
        """The request as inference takes it (its observation checked, its instruction and robo.* fields
        typed and within bounds), or ProtocolError naming what is wrong. Cheap: the event loop runs it."""
        if not isinstance(request, dict):
            raise protocol.ProtocolError("a request is a map of observation keys to arrays")
        out: dict[str, Any] = {"obs": self.check(request)}
        task = request.get("task", request.get("prompt"))
        if task is not None:
            if not isinstance(task, str):
                raise protocol.ProtocolError(f"task: expected a string, got {type(task).__name__}")
            if len(task) > self.max_instruction_chars:
                raise protocol.ProtocolError(f"task: {len(task)} characters, the most this server takes is "
                                             f"{self.max_instruction_chars} (deploy.max_instruction_chars)", "too_long")
        out["task"] = task
        for key in INT_FIELDS:
            if key in request:
                value = request[key]
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < 2**63:
                    raise protocol.ProtocolError(f"{key}: expected a non-negative int, got {value!r:.40}")
                out[key] = int(value)
        prefix = request.get("robo.prefix")
        if prefix is not None and self.rtc and len(prefix):
            chunk, dim = self.policy.chunk_length, self.policy.action_dim
            if not isinstance(prefix, np.ndarray) or prefix.dtype.kind != "f" or prefix.ndim != 2 \
                    or prefix.shape[1] != dim or not 0 < prefix.shape[0] <= chunk:
                raise protocol.ProtocolError(f"robo.prefix: expected (n, {dim}) float actions, 0 < n <= {chunk}")
            if not np.isfinite(prefix).all():
                raise protocol.ProtocolError("robo.prefix: not finite")
            delay = request.get("robo.delay", len(prefix))
            if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or not 0 <= delay < chunk:
                raise protocol.ProtocolError(f"robo.delay: expected an int in [0, {chunk}), got {delay!r:.40}")
            out["robo.prefix"], out["robo.delay"] = np.array(prefix, np.float32), int(delay)  # a writable copy
        return out

    def infer(self, request: dict) -> dict[str, Any]:
        """One request's reply."""
        return self.run(self.validate(request))

    def run(self, checked: dict[str, Any]) -> dict[str, Any]:
        """The reply to a request `validate` returned (the inference thread runs it)."""
        import torch

        from robo.policy.base import observation_to_batch

        batch = observation_to_batch(checked["obs"], task=checked["task"])
        t0 = time.perf_counter()
        # a client may fix the sampling noise (robo.seed): then the chunk is a function of the
        # observation alone, so chunks requested one after another agree on their mode
        generator = torch.Generator().manual_seed(checked["robo.seed"]) if "robo.seed" in checked \
            else self.generator
        if "robo.prefix" in checked:
            chunk = self.policy.predict_guided(batch, torch.from_numpy(checked["robo.prefix"][None]),
                                                checked["robo.delay"], generator, guidance=self.rtc_guidance)
        else:
            chunk = self.policy.predict_action_chunk(batch, generator)
        reply: dict[str, Any] = {"actions": chunk[0].cpu().numpy().astype(np.float32)}
        if "robo.timestep" in checked:
            reply["robo.timestep"] = checked["robo.timestep"]
            reply["robo.infer_ms"] = (time.perf_counter() - t0) * 1000.0
        if "robo.id" in checked:
            reply["robo.id"] = checked["robo.id"]
        return reply


async def _send(ws, frame: bytes) -> None:
    try:
        await ws.send(frame)
    except Exception:  # noqa: BLE001 - the client left while its reply was on the way
        pass


def tls_context(cert_file: str, key_file: str) -> ssl.SSLContext:
    """The server's TLS: this certificate (and chain) with its key, TLS 1.2 at the least."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    try:
        ctx.load_cert_chain(str(Path(cert_file).expanduser()), str(Path(key_file).expanduser()))
    except (OSError, ssl.SSLError) as exc:
        raise RoboError(f"deploy.tls_cert_file {cert_file} / tls_key_file {key_file}: cannot load them "
                        f"({exc.__class__.__name__}: {exc})") from None
    return ctx


class PolicyServer:
    def __init__(self, service: InferenceService, host: str = "127.0.0.1", port: int = 8000,
                 token: str | None = None, max_frame_bytes: int = protocol.MAX_FRAME_BYTES,
                 extra_latency_ms: float = 0.0, tls: ssl.SSLContext | None = None, max_connections: int = 16,
                 log=None, workers=None):
        if host not in LOOPBACK and not token:
            raise RoboError(f"deploy.host={host} reaches beyond this machine: give the server a token (export it "
                            "in $ROBO_DEPLOY_TOKEN, deploy.token_env, or put it in deploy.token_file; clients send "
                            "it as `Authorization: Api-Key <token>`), or serve on 127.0.0.1")
        self.service, self.host, self.port, self.token = service, host, port, token
        self.max_frame_bytes, self.extra_latency_s = max_frame_bytes, extra_latency_ms / 1000.0
        self.tls, self.max_connections = tls, max_connections
        # in this process, one inference thread (torch's Python code holds the GIL: two would only slow
        # each other); with a WorkerPool, one thread per worker process, each waiting on its pipe
        slots = len(workers.procs) if workers is not None else 1
        self.workers = workers
        self.pool = ThreadPoolExecutor(slots, thread_name_prefix="robo-infer")
        self.scheduler = FairScheduler(self.pool, workers.run if workers is not None else service.run, slots)
        self.meta = protocol.pack(service.metadata())
        self.served = self.refused = self.errors = 0
        self.open = self.connections = 0
        self.log = log or (lambda message: None)

    def _authorise(self, connection, request):
        if request.path in ("/healthz", "/health"):
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        if self.open >= self.max_connections:
            self.refused += 1
            return connection.respond(http.HTTPStatus.SERVICE_UNAVAILABLE,
                                      f"busy: {self.open} connections, the most this server takes "
                                      "(deploy.max_connections); try again\n")
        if self.token:
            sent = request.headers.get("Authorization", "")
            if not hmac.compare_digest(sent.encode(), f"Api-Key {self.token}".encode()):
                return connection.respond(http.HTTPStatus.UNAUTHORIZED, "missing or wrong Api-Key\n")
        return None

    async def _connection(self, ws) -> None:
        loop = asyncio.get_running_loop()
        self.open += 1
        self.connections += 1
        conn, strikes = self.connections, 0
        try:
            await ws.send(self.meta)
            async for frame in ws:
                try:
                    checked = self.service.validate(protocol.unpack(frame))
                    reply = await self.scheduler.submit(conn, checked)
                except protocol.ProtocolError as exc:
                    self.errors += 1
                    strikes += 1
                    await ws.send(f"error: {exc.code}: {exc}")
                    if strikes >= MAX_STRIKES:  # a client that only sends junk costs the others; it goes
                        await ws.close(1008, f"{MAX_STRIKES} bad requests in a row")
                        return
                    await asyncio.sleep(min(BACKOFF_MAX_S, BACKOFF_S * 2 ** (strikes - 1)))
                    continue
                except Exception as exc:  # noqa: BLE001 - one request's failure is that client's error frame
                    self.errors += 1
                    self.log(f"inference failed for a request: {type(exc).__name__}: {exc}")
                    await ws.send("error: internal: inference failed (the server's log says why)")
                    continue
                if self.extra_latency_s:  # injected network delay: it delays this reply, not the next request
                    out = protocol.pack(reply)
                    loop.call_later(self.extra_latency_s, lambda f=out: asyncio.ensure_future(_send(ws, f)))
                else:
                    await ws.send(protocol.pack(reply))
                self.served += 1
                strikes = 0
        except ConnectionClosed:
            pass  # the client went (a reset, a dropped network): nothing to answer, nothing to log
        finally:
            self.open -= 1
            self.scheduler.forget(conn)

    async def serve(self, ready: asyncio.Event | None = None, stop: asyncio.Event | None = None) -> None:
        from websockets.asyncio.server import serve

        # open_timeout: a handshake not finished in 10 s (a half-open or slowloris connection) is closed
        async with serve(self._connection, self.host, self.port, max_size=self.max_frame_bytes, compression=None,
                         process_request=self._authorise, max_queue=4, ping_interval=20, open_timeout=10,
                         ssl=self.tls) as server:
            self.port = next(iter(server.sockets)).getsockname()[1]
            if ready is not None:
                ready.set()
            await (stop.wait() if stop is not None else asyncio.Future())


def server_from(checkpoint: str | Path, options) -> PolicyServer:
    """The server `robo deploy serve` runs, from the deploy node (the token from its variable or file)."""
    from robo.console import warn
    from robo.secrets import read_secret

    token = read_secret(options.token_env, options.token_file, "deploy.token_file")
    tls = tls_context(options.tls_cert_file, options.tls_key_file) if options.tls_cert_file else None
    if options.host not in LOOPBACK and tls is None:
        warn(f"deploy.host={options.host} without TLS: the token and the observations travel in clear; give the "
             "server deploy.tls_cert_file and deploy.tls_key_file")
    service = InferenceService(checkpoint, rtc_guidance=options.rtc_guidance,
                               max_instruction_chars=options.max_instruction_chars)
    workers = None
    if options.workers > 1:
        from robo.deploy.workers import WorkerPool

        workers = WorkerPool(checkpoint, options.workers, rtc_guidance=options.rtc_guidance,
                             threads=max(1, (os.cpu_count() or 1) // options.workers))
    return PolicyServer(service, options.host, options.port, token, int(options.max_frame_mb * 2**20),
                        options.extra_latency_ms, tls, options.max_connections, log=warn, workers=workers)


def _requires_line(keys: list[str]) -> str:
    if not keys:
        return ""
    return (f"; reads {', '.join(keys)}: the simulator's object poses, which the robot must send with every "
            "observation (a real robot has no such sensor)")


def serve(checkpoint: str | Path, options) -> dict[str, Any]:
    """`robo deploy serve`: serve the checkpoint until interrupted (Ctrl-C)."""
    from robo.console import console

    server = server_from(checkpoint, options)
    service = server.service

    async def main() -> None:
        ready = asyncio.Event()
        task = asyncio.create_task(server.serve(ready))
        await ready.wait()
        meta = service.metadata()
        scheme = "wss" if server.tls else "ws"
        console.print(f"serving {meta['policy']} ({checkpoint}, step {meta['robo']['step']}) at "
                      f"{scheme}://{server.host}:{server.port}; chunk {meta['chunk_length']}, real-time chunking "
                      f"{'yes' if service.rtc else 'no'}{'; token required' if server.token else ''}"
                      f"{f'; {options.workers} inference workers' if server.workers else ''}"
                      f"{_requires_line(service.requires())}; Ctrl-C stops",
                      soft_wrap=True)  # one line: the address is copied and parsed
        await task

    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
    finally:
        if server.workers is not None:
            server.workers.close()
    return {"requests_served": server.served, "requests_refused": server.errors, "connections_refused": server.refused}
