"""The policy server: openpi's client unchanged, robo's extension, checks, auth, abuse."""

from __future__ import annotations

import os
import random
import re
import socket
import threading
import time
import urllib.request

import msgpack
import numpy as np
import pytest
from deploy_helpers import Running

from robo.deploy import protocol
from robo.deploy.client import PolicyClient, ServerError
from robo.errors import RoboError


def state():
    return {"observation.state": np.random.default_rng(0).normal(size=4).astype(np.float32)}


def test_openpis_client_uses_a_robo_checkpoint_unchanged(serving):
    from openpi_client.websocket_client_policy import WebsocketClientPolicy

    server = serving("diffusion")
    policy = WebsocketClientPolicy("127.0.0.1", server.port)
    meta = policy.get_server_metadata()
    assert meta["policy"] == "diffusion" and meta["robo"]["protocol"] == protocol.PROTOCOL
    out = policy.infer(state())
    assert out["actions"].shape == (meta["chunk_length"], 2) and out["actions"].dtype == np.float32
    assert "robo.timestep" not in out  # the extension only answers requests that use it


def test_the_asynchronous_extension_stamps_chunks(serving):
    server = serving("diffusion")
    client = PolicyClient("127.0.0.1", server.port)
    meta = client.connect()
    assert meta["robo"]["n_obs_steps"] == 2 and meta["robo"]["rtc"] is True
    window = np.stack([state()["observation.state"]] * 2)  # the policy's two frames, oldest first
    out = client.infer({"observation.state": window, "robo.timestep": 41, "robo.id": 5, "robo.seed": 3})
    assert out["robo.timestep"] == 41 and out["robo.id"] == 5 and out["robo.infer_ms"] > 0
    again = client.infer({"observation.state": window, "robo.timestep": 41, "robo.seed": 3})
    assert np.array_equal(out["actions"], again["actions"])  # a fixed seed: the same chunk
    prefix = np.tile(np.array([[0.3, 1.1]], np.float32), (6, 1))
    rtc = client.infer({"observation.state": window, "robo.timestep": 42, "robo.prefix": prefix, "robo.delay": 3})
    assert np.allclose(rtc["actions"][:3], prefix[:3])  # the actions executed meanwhile are frozen


@pytest.mark.parametrize(("obs", "says"), [
    ({}, "missing observation 'observation.state'"),
    ({"observation.state": np.zeros(4, np.float64)}, "expected float32 [4] (or a window [2, 4]), got float64 [4]"),
    ({"observation.state": np.zeros(5, np.float32)}, "got float32 [5]"),
    ({"observation.state": [0.0, 0.0, 0.0, 0.0]}, "got list"),
    ({"observation.state": np.full(4, np.nan, np.float32)}, "not finite"),
])
def test_bad_observations_get_an_error_frame_and_the_connection_stays(serving, obs, says):
    server = serving("diffusion")
    client = PolicyClient("127.0.0.1", server.port)
    client.connect()
    with pytest.raises(ServerError, match=re.escape(says)):
        client.infer(obs)
    assert client.infer(state())["actions"].shape[1] == 2  # the same connection serves on


def test_beyond_loopback_a_token_is_required_and_checked(ckpt):
    from robo.deploy.server import InferenceService, PolicyServer

    with pytest.raises(RoboError, match="deploy.token"):
        PolicyServer(InferenceService(ckpt["bc"]), "0.0.0.0", 0)
    server = Running(ckpt["bc"], host="0.0.0.0", token="s3cret")
    try:
        with pytest.raises(Exception, match="401"):
            PolicyClient("127.0.0.1", server.port, token="wrong").connect()
        with pytest.raises(Exception, match="401"):
            PolicyClient("127.0.0.1", server.port).connect()
        assert PolicyClient("127.0.0.1", server.port, token="s3cret").connect()["policy"] == "bc"
        with urllib.request.urlopen(f"http://127.0.0.1:{server.port}/healthz", timeout=5) as r:
            assert r.status == 200
    finally:
        server.close()


def rss_mb() -> float:
    with open(f"/proc/{os.getpid()}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024


def test_a_thousand_malformed_frames_never_stall_a_good_client(serving):
    """Random bytes, truncated msgpack, wrong dtypes and shapes, missing keys, oversize frames and
    slow senders against a live server: each gets an error or its connection closed, a
    well-behaved client is served throughout, memory stays bounded."""
    from websockets.sync.client import connect

    server = serving("cameras", max_frame_bytes=2**20)
    good = PolicyClient("127.0.0.1", server.port)
    meta = good.connect()
    frame = {k: np.zeros(f["shape"], np.dtype(f["dtype"])) for k, f in meta["robo"]["features"].items()}
    served, worst, stop = [], [0.0], threading.Event()

    def well_behaved():
        while not stop.is_set():
            t = time.monotonic()
            assert good.infer(frame, timeout_s=10)["actions"].shape[1] == 6
            worst[0] = max(worst[0], time.monotonic() - t)
            served.append(1)

    thread = threading.Thread(target=well_behaved)
    thread.start()
    rnd = random.Random(0)
    valid = protocol.pack(frame)
    kinds = {"random": lambda: rnd.randbytes(rnd.randint(1, 4000)),
             "truncated": lambda: valid[: rnd.randint(1, len(valid) - 1)],
             "dtype": lambda: protocol.pack({**frame, "observation.state": np.zeros(6, np.int32)}),
             "shape": lambda: protocol.pack({**frame, "observation.images.top": np.zeros((95, 96, 3), np.uint8)}),
             "missing": lambda: protocol.pack({"observation.state": frame["observation.state"]}),
             "not a map": lambda: msgpack.packb([1, 2, 3]), "text": lambda: "hello"}
    rss0 = rss_mb()
    counts, lock = {"answered": 0, "closed": 0, "wrong": []}, threading.Lock()

    def hostile(first: int) -> None:
        # 125 of the thousand on a connection of its own: the server makes each bad frame in a row
        # wait longer, so one connection sending them all would take a minute
        ws = connect(f"ws://127.0.0.1:{server.port}", max_size=None, legacy=True)
        ws.recv()
        for i in range(first, 1000, 8):
            kind = list(kinds)[i % len(kinds)] if i % 50 else "oversize"
            with lock:
                data = rnd.randbytes(2**20 + 10) if kind == "oversize" else kinds[kind]()
            try:
                ws.send(data)
                reply = ws.recv(timeout=10)
            except Exception:  # noqa: BLE001 - the server closed this connection: open another
                outcome = "closed"
                ws = connect(f"ws://127.0.0.1:{server.port}", max_size=None, legacy=True)
                ws.recv()
            else:
                outcome = "answered" if isinstance(reply, str) and reply.startswith("error") else "wrong"
            with lock:
                if outcome == "wrong":
                    counts["wrong"].append((kind, reply))
                else:
                    counts[outcome] += 1
        ws.close()

    attackers = [threading.Thread(target=hostile, args=(k,)) for k in range(8)]
    for a in attackers:
        a.start()
    for a in attackers:
        a.join(120)
    answered, closed = counts["answered"], counts["closed"]
    assert not counts["wrong"], counts["wrong"][:3]
    slow = [socket.create_connection(("127.0.0.1", server.port)) for _ in range(5)]  # never finish a handshake
    for s in slow:
        s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")
    time.sleep(1.0)
    stop.set()
    thread.join(30)
    for s in slow:
        s.close()
    assert answered + closed == 1000 and answered > 900 and closed >= 20  # oversize frames close
    assert len(served) > 20 and worst[0] < 5.0, (len(served), worst[0])
    assert rss_mb() - rss0 < 200


def test_a_policy_trained_on_the_simulators_object_state_says_so_at_connect(tmp_path):
    """The handshake names observation.environment_state as something the robot must send, and
    `robo deploy run` on a robot that has no such reading stops with that said."""
    from types import SimpleNamespace

    from deploy_helpers import OBSTACLE, checkpoint

    from robo.deploy.run import _check_fit

    feats = {**OBSTACLE, "observation.environment_state": {"dtype": "float32", "shape": [3], "names": None}}
    plain = checkpoint(tmp_path / "plain", "bc", feats, cameras=[])
    oracle = checkpoint(tmp_path / "oracle", "bc", feats, cameras=[], environment_state=True)
    metas = {}
    for name, ckpt in (("plain", plain), ("oracle", oracle)):
        server = Running(ckpt)
        try:
            metas[name] = PolicyClient("127.0.0.1", server.port).connect()
        finally:
            server.close()
    assert metas["plain"]["robo"]["requires"] == []
    assert "observation.environment_state" not in metas["plain"]["robo"]["features"]
    assert metas["oracle"]["robo"]["requires"] == ["observation.environment_state"]
    arm = SimpleNamespace(features=OBSTACLE, joints=["x", "y"], fps=30)
    _check_fit(metas["plain"], arm)  # the robot's own sensors are enough
    with pytest.raises(RoboError, match="reads 'observation.environment_state', which this robot does not observe "
                       r"\(the simulator's object poses"):
        _check_fit(metas["oracle"], arm)
