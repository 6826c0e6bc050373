"""The robot side of `robo deploy`: a policy client and the control loop that never waits for it.

numpy, msgpack and websockets only (no torch): this module is what a robot computer needs.

- `PolicyClient`: openpi's client protocol (metadata on connect, `infer(obs) -> {"actions"}`),
  with robo's asynchronous extension.
- `Channel`: the client in a background thread. The control loop hands it the latest
  observation and picks up chunks when they arrive; deadlines, round-trip times on a monotonic
  clock, and reconnection with a fresh handshake live here.
- `drive`: the control loop at the task's rate: an action queue refilled ahead of time, chunks
  merged where they overlap, the position held when the queue runs dry.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robo.deploy import protocol


class ServerError(RuntimeError):
    """The server answered with an error frame, or is unreachable."""


class PolicyClient:
    """A synchronous connection to a policy server (openpi's WebsocketClientPolicy protocol)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8000, token: str | None = None,
                 timeout_s: float = 10.0, max_frame_bytes: int = protocol.MAX_FRAME_BYTES,
                 tls_ca_file: str | None = None):
        self.uri = f"{'wss' if tls_ca_file else 'ws'}://{host}:{port}"
        self.token, self.timeout_s, self.max_frame_bytes = token, timeout_s, max_frame_bytes
        self.tls = None
        if tls_ca_file:  # wss://, trusting only what this CA bundle signed, the host name checked
            import ssl

            self.tls = ssl.create_default_context(cafile=str(tls_ca_file))
        self.ws = None
        self.metadata: dict[str, Any] = {}

    def connect(self) -> dict[str, Any]:
        from websockets.sync.client import connect

        headers = {"Authorization": f"Api-Key {self.token}"} if self.token else None
        self.ws = connect(self.uri, additional_headers=headers, compression=None, max_size=self.max_frame_bytes,
                          open_timeout=self.timeout_s, close_timeout=1.0, legacy=True, ssl=self.tls)
        self.metadata = protocol.unpack(self.ws.recv(timeout=self.timeout_s))
        return self.metadata

    def infer(self, obs: dict[str, Any], timeout_s: float | None = None) -> dict[str, Any]:
        if self.ws is None:
            self.connect()
        self.ws.send(protocol.pack(obs))
        reply = self.ws.recv(timeout=timeout_s or self.timeout_s)
        if isinstance(reply, str):
            raise ServerError(reply)
        return protocol.unpack(reply)

    def close(self) -> None:
        if self.ws is not None:
            self.ws.close()
            self.ws = None


@dataclass
class Reply:
    timestep: int
    actions: np.ndarray
    rtt_s: float
    infer_s: float | None = None  # the server's own compute time for it (robo.infer_ms)


class Channel:
    """A connection to the policy server worked by two background threads, so `send` never blocks
    the control loop: requests go out as they come (several may be in flight: network latency
    is pipelined), replies are collected as they arrive (`replies`).

    A request without its reply after `deadline_s` is given up; a connection that fails or goes
    silent past the deadline is re-made, with a fresh handshake (the metadata is read again).
    Round trips are measured on the monotonic clock of this machine only.
    """

    def __init__(self, client: PolicyClient, deadline_s: float = 1.0, log: Callable[[str], None] = print):
        self.client, self.deadline_s, self.log = client, deadline_s, log
        self._outbox: list[dict[str, Any]] = []
        self._sent: dict[int, tuple[int, float]] = {}  # request id -> (timestep, monotonic send time)
        self._ids = 0
        self._replies: list[Reply] = []
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.connected = threading.Event()
        self.rtts: list[float] = []
        self.infers: list[float] = []  # the server's compute time per request, as it reports it
        self.reconnects = 0
        self.timeouts = 0
        self.errors: list[str] = []
        self._listening = None  # the connection the receiver thread reads
        self._thread = threading.Thread(target=self._run, name="robo-deploy-send", daemon=True)

    def start(self) -> Channel:
        self._thread.start()
        return self

    @property
    def in_flight(self) -> int:
        with self._lock:
            return len(self._outbox) + len(self._sent)

    def send(self, obs: dict[str, Any]) -> None:
        with self._lock:
            self._ids += 1
            self._outbox.append({**obs, "robo.id": self._ids})
        self._wake.set()

    def replies(self) -> list[Reply]:
        with self._lock:
            out, self._replies = self._replies, []
        return out

    def new_episode(self) -> None:
        """Forget what is queued or in flight: replies to an earlier episode's requests are dropped."""
        with self._lock:
            self._outbox.clear()
            self._sent.clear()
            self._replies.clear()

    def rtt_s(self) -> float | None:
        """Recent round trip (median of the last 5)."""
        with self._lock:
            return float(np.median(self.rtts[-5:])) if self.rtts else None

    def infer_s(self) -> float:
        """The server's recent compute time per request (median of the last 5; 0 if unreported)."""
        with self._lock:
            return float(np.median(self.infers[-5:])) if self.infers else 0.0

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5)
        self.client.close()

    def _run(self) -> None:
        backoff = 0.05
        while not self._stop.is_set():
            if self.client.ws is None:
                try:
                    self.client.connect()
                except Exception as exc:  # noqa: BLE001 - unreachable or refused: retry with backoff
                    self.connected.clear()
                    self._note(f"cannot reach {self.client.uri} ({type(exc).__name__}); retrying")
                    self._stop.wait(backoff)
                    backoff = min(backoff * 2, 0.5)
                    continue
                backoff = 0.05
            if self._listening is not self.client.ws:  # a new connection (or one made before start)
                self._listening = self.client.ws
                self.connected.set()
                threading.Thread(target=self._receive, args=(self.client.ws,), name="robo-deploy-recv",
                                 daemon=True).start()
            self._wake.wait(0.02)
            self._wake.clear()
            self._expire()
            with self._lock:
                batch, self._outbox = self._outbox, []
            for obs in batch:
                try:
                    ws = self.client.ws
                    if ws is None:
                        break
                    with self._lock:
                        self._sent[obs["robo.id"]] = (int(obs.get("robo.timestep", 0)), time.monotonic())
                    ws.send(protocol.pack(obs))
                except Exception as exc:  # noqa: BLE001 - a dropped connection: re-made above
                    self._drop(f"sending failed ({type(exc).__name__})")
                    break

    def _receive(self, ws) -> None:
        while not self._stop.is_set() and self.client.ws is ws:
            try:
                frame = ws.recv(timeout=0.1)
            except TimeoutError:
                continue
            except Exception as exc:  # noqa: BLE001 - closed or reset: the sender re-connects
                if self.client.ws is ws and not self._stop.is_set():  # not our own close()
                    self._drop(f"connection lost ({type(exc).__name__})")
                return
            if isinstance(frame, str):
                self._note(f"server: {frame[:200]}")
                continue
            try:
                reply = protocol.unpack(frame)
                rid = int(reply["robo.id"]) if "robo.id" in reply else None
                actions = np.asarray(reply["actions"], np.float32)
                infer = float(reply["robo.infer_ms"]) / 1000 if "robo.infer_ms" in reply else None
            except (protocol.ProtocolError, KeyError, TypeError, ValueError) as exc:
                self._note(f"bad reply ({exc})")
                continue
            with self._lock:
                if rid is None and self._sent:  # a server without robo's extension answers in order
                    rid = min(self._sent)
                sent = self._sent.pop(rid, None)
                if sent is not None:
                    rtt = time.monotonic() - sent[1]
                    self.rtts.append(rtt)
                    if infer is not None:
                        self.infers.append(infer)
                    self._replies.append(Reply(sent[0], actions, rtt, infer))

    def _expire(self) -> None:
        """Give up requests past their deadline; a server silent past it gets a new connection."""
        now = time.monotonic()
        with self._lock:
            late = [s for s, (_, t) in self._sent.items() if now - t > self.deadline_s]
            for s in late:
                del self._sent[s]
            self.timeouts += len(late)
        if late:
            self._drop(f"no reply within {self.deadline_s * 1000:.0f} ms")

    def _drop(self, why: str) -> None:
        self._note(f"{why}; reconnecting to {self.client.uri}")
        ws, self.client.ws = self.client.ws, None
        self.connected.clear()
        self.reconnects += 1
        with self._lock:
            self._sent.clear()
        if ws is not None:
            try:
                ws.close()
            except Exception:  # noqa: BLE001 - closing a broken socket
                pass

    def _note(self, message: str) -> None:
        if not self.errors or self.errors[-1] != message:
            self.log(message)
        self.errors.append(message)


# ---- merging overlapping chunks -------------------------------------------------------------------
def weighted_average(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    return 0.3 * old + 0.7 * new


def latest_only(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    return new


def average(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    return 0.5 * (old + new)


def conservative(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    return old


AGGREGATES: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "weighted_average": weighted_average, "latest_only": latest_only, "average": average,
    "conservative": conservative,
}


@dataclass
class LoopOptions:
    mode: str = "async"  # async | sync (wait for each chunk: the baseline)
    chunk_threshold: float = 0.5  # request when the queue holds <= this share of a chunk
    similarity: float = 0.01  # skip an observation this close to the last one sent (normalised units)
    aggregate: str = "weighted_average"
    rtc: bool = False
    fps: float = 30.0
    task: str | None = None
    seed: int | None = None  # fixed sampling noise for the episode's requests (robo.seed); None: the server's


@dataclass
class EpisodeLog:
    """What one driven episode did, step by step (for the latency benchmark's figures)."""

    actions: list[np.ndarray] = field(default_factory=list)
    chunk_of_step: list[int] = field(default_factory=list)  # -1: held (no action queued)
    requests: int = 0
    skipped_similar: int = 0
    success: bool = False
    wall_s: float = 0.0
    held_steps: int = 0  # control ticks with no action to execute, after the first one arrived
    startup_ticks: int = 0  # ticks before the first action arrived (the same wait for every mode)

    @property
    def idle_share(self) -> float:
        return self.held_steps / max(1, len(self.actions) - self.startup_ticks)


def drive(robot: Any, channel: Channel, metadata: dict[str, Any], options: LoopOptions,
          on_hold: Callable[[str], None] | None = None) -> EpisodeLog:
    """One episode at `options.fps`: the control loop runs on its own clock and never waits for
    the network; an empty queue holds the last commanded position (never replays old actions).

    Chunks are stamped with the robot's progress, the count of queued actions it executed, not
    with clock ticks: while the arm holds still nothing progresses, so a chunk that arrives late
    still starts where the arm is; actions for progress already made are dropped.
    """
    robo_meta = metadata.get("robo", {})
    chunk = int(metadata.get("chunk_length", 1))
    n_execute = int(robo_meta.get("n_action_steps", chunk))
    keys = list(robo_meta.get("features", {}))
    scales = {k: np.asarray(v["scale"], np.float32) for k, v in robo_meta.get("state_normalization", {}).items()}
    merge = AGGREGATES["latest_only" if options.rtc else options.aggregate]
    sync = options.mode == "sync"
    period = 1.0 / options.fps
    window = int(robo_meta.get("n_obs_steps", 1))  # the policy reads the last `window` ticks' frames
    history: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    queue: dict[int, tuple[np.ndarray, int]] = {}  # progress index -> (action, chunk id)
    log = EpisodeLog()
    last_sent: dict[str, np.ndarray] | None = None
    held = robot.read_joints().astype(np.float32)
    holding = False
    done, chunk_id, last_request, tick = 0, 0, -(10**9), 0  # done: actions executed
    channel.new_episode()
    start = time.monotonic()
    next_tick = start
    while not (robot.terminated or robot.truncated):
        for reply in channel.replies():
            chunk_id += 1
            for j, action in enumerate(reply.actions[: n_execute if sync else len(reply.actions)]):
                step = reply.timestep + j
                if step < done:
                    continue  # already executed
                queue[step] = (merge(queue[step][0], action), chunk_id) if step in queue else (action, chunk_id)
        obs = robot.get_observation()
        for key in keys:
            if key in obs:
                history[key] = (history[key] + [np.asarray(obs[key])])[-window:]
        ahead = len(queue)
        if sync:
            want = ahead == 0 and not channel.in_flight
        else:
            # a reply lands `late` ticks after its observation; requests `gap` ticks apart keep the
            # queue covered however long the network takes (several may be in flight)
            rtt = channel.rtt_s()
            if rtt is None:  # no round trip measured yet: one request at a time
                want = ahead <= options.chunk_threshold * chunk and not channel.in_flight
            else:  # the lead must outlast the round trip, however small chunk_threshold is
                late = math.ceil(rtt / period)
                gap = max(1, min(chunk - late - 2, int(options.chunk_threshold * chunk)))
                # never faster than the server computes (with headroom): a backlog there would
                # lengthen every round trip, shrink the gap and grow the backlog further
                gap = max(gap, math.ceil(1.5 * channel.infer_s() / period))
                lead = max(options.chunk_threshold * chunk, min(late + 2, chunk - 1))
                want = ahead <= lead and tick - last_request >= gap
        if want:
            if ahead and last_sent is not None and _similar(obs, last_sent, scales, options.similarity):
                log.skipped_similar += 1
            else:
                request = {k: _window(history[k], window) for k in keys if history[k]}
                request["robo.timestep"] = done
                if options.task is not None:
                    request["task"] = options.task
                if options.seed is not None:
                    request["robo.seed"] = options.seed
                if options.rtc and ahead:
                    rtt = channel.rtt_s() or 0.0
                    request["robo.delay"] = min(ahead, math.ceil(rtt / period) + 1)
                    request["robo.prefix"] = np.stack([queue[s][0] for s in sorted(queue)])
                channel.send(request)
                last_request = tick
                last_sent = {k: np.array(obs[k]) for k in scales if k in obs}
                log.requests += 1
        if done in queue:
            action, cid = queue.pop(done)
            done += 1
            if holding and on_hold is not None:
                on_hold(f"tick {tick}: actions again, resuming")
            holding = False
        else:
            action, cid = held, -1  # the queue ran dry: stay where the arm was last sent
            if done == 0:
                log.startup_ticks += 1
            else:
                log.held_steps += 1
            if not holding and on_hold is not None and tick > 0:
                why = "waiting for the next chunk" if channel.connected.is_set() else "server unreachable"
                on_hold(f"tick {tick}: no action queued ({why}); holding position")
            holding = True
        held = np.asarray(robot.send_action(action), np.float32)
        log.actions.append(held)
        log.chunk_of_step.append(cid)
        tick += 1
        next_tick += period
        delay = next_tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            next_tick = time.monotonic()  # overran: do not try to catch up with a burst
    log.success = bool(robot.last_info.get("is_success", False))
    log.wall_s = time.monotonic() - start
    return log


def _window(frames: list[np.ndarray], n: int) -> np.ndarray:
    """The last n frames stacked, the oldest repeated while there are fewer (as training pads)."""
    if n == 1:
        return frames[-1]
    return np.stack([frames[0]] * (n - len(frames)) + frames[-n:])


def _similar(obs: dict, last: dict[str, np.ndarray], scales: dict[str, np.ndarray], threshold: float) -> bool:
    """Whether the state moved less than `threshold` (in the policy's normalised units) since `last`."""
    if not scales:
        return False
    for key, scale in scales.items():
        if key in obs and key in last:
            if np.max(np.abs((np.asarray(obs[key]) - last[key]) / np.maximum(scale, 1e-6))) >= threshold:
                return False
    return True


def boundary_jerk(log: EpisodeLog) -> tuple[float, float]:
    """Mean |third difference| of the executed actions at chunk boundaries and within chunks."""
    a = np.asarray(log.actions)
    if len(a) < 4:
        return math.nan, math.nan
    jerk = np.abs(a[3:] - 3 * a[2:-1] + 3 * a[1:-2] - a[:-3]).max(axis=1)
    ids = np.asarray(log.chunk_of_step)
    at = np.arange(3, len(a))
    moving = (ids[at] >= 0) & (ids[at - 1] >= 0) & (ids[at - 2] >= 0) & (ids[at - 3] >= 0)
    boundary = moving & (ids[at] != ids[at - 1])
    within = moving & (ids[at] == ids[at - 1]) & (ids[at - 1] == ids[at - 2]) & (ids[at - 2] == ids[at - 3])
    return (float(jerk[boundary].mean()) if boundary.any() else math.nan,
            float(jerk[within].mean()) if within.any() else math.nan)
