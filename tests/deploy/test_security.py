"""The policy server's secrets, TLS and limits: no token in any config, log or file; wss:// with a
certificate the client checks; bounded instructions, connections and robo.* fields; short error codes."""

from __future__ import annotations

import os
import re
import secrets
import signal
import ssl
import subprocess
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from deploy_helpers import Running, certificates
from robo_testing import copy_project, robo, robo_cmd, sigint_default

from robo.deploy import protocol
from robo.deploy.client import PolicyClient, ServerError
from robo.errors import RoboError


def obs(**extra):
    return {"observation.state": np.zeros(4, np.float32), **extra}


@pytest.mark.parametrize("how", [["deploy.token=s3cret"], ["--params", "params.yaml", "deploy.token=s3cret"]])
def test_a_token_is_never_a_config_value(tmp_path, how):
    project = copy_project(tmp_path / "p")
    out = robo("deploy", "serve", *how, cwd=project)
    assert out.returncode == 2
    assert "deploy.token: a secret is never a config value" in out.stderr and "token_env" in out.stderr, out.stderr


def test_the_token_comes_from_a_file_only_its_owner_reads(tmp_path, ckpt):
    from robo.secrets import read_secret

    path = tmp_path / "token"
    path.write_text("from-a-file\n")
    path.chmod(0o644)
    with pytest.raises(RoboError, match=r"readable by others \(mode 644\); chmod 600"):
        read_secret("ROBO_DEPLOY_TOKEN", str(path), "deploy.token_file")
    path.chmod(0o600)
    assert read_secret("ROBO_DEPLOY_TOKEN", str(path), "deploy.token_file") == "from-a-file"
    os.environ["ROBO_TEST_TOKEN"] = "from-the-env"
    try:
        assert read_secret("ROBO_TEST_TOKEN", None, "x") == "from-the-env"
    finally:
        del os.environ["ROBO_TEST_TOKEN"]
    assert read_secret("ROBO_NO_SUCH_VARIABLE", None, "x") is None


def test_a_served_run_with_a_token_leaves_no_trace_of_it_anywhere(tmp_path, ckpt):
    """`robo deploy serve` beyond loopback with the token in $ROBO_DEPLOY_TOKEN, a client served
    through it, then every file of the project (MLflow's store and artifacts, params, the
    checkpoint) searched for the token's bytes."""
    project = copy_project(tmp_path / "p")
    token = secrets.token_hex(16)
    checkpoint = project / "data" / "ckpt"
    checkpoint.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(["cp", "-r", str(ckpt["bc"]), str(checkpoint)], check=True)
    env = {**os.environ, "ROBO_DEPLOY_TOKEN": token}
    env.pop("ROBO_PROJECT", None)
    proc = subprocess.Popen(robo_cmd("deploy", "serve", f"paths.checkpoint={checkpoint}", "deploy.host=0.0.0.0",
                                     "deploy.port=0"), cwd=project, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, preexec_fn=sigint_default)
    try:
        port = None
        for line in proc.stdout:
            if m := re.search(r"serving .* at ws://0\.0\.0\.0:(\d+)", line):
                port = int(m.group(1))
                break
        assert port, "the server did not say where it serves"
        with pytest.raises(Exception, match="401"):
            PolicyClient("127.0.0.1", port).connect()
        client = PolicyClient("127.0.0.1", port, token=token)
        assert client.connect()["policy"] == "bc" and client.infer(obs())["actions"].shape[1] == 2
        client.close()
    finally:
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=60)[0]
    assert proc.returncode == 0, rest
    assert (project / ".robo" / "mlflow.db").is_file()  # the stage's run was tracked
    leaks = [p for p in project.rglob("*") if p.is_file() and token.encode() in p.read_bytes()]
    assert leaks == [], leaks


def test_redaction_blanks_every_secret_named_key_at_any_depth():
    from robo.secrets import REDACTED, redact, redact_overrides

    data = {"deploy": {"token": "x", "token_env": "ROBO_DEPLOY_TOKEN", "tls_key_file": "k.pem"},
            "list": [{"api_key": "y", "keep": 1}], "policy": {"max_tokens": 24, "keypoint_tokens": True}}
    assert redact(data) == {"deploy": {"token": REDACTED, "token_env": "ROBO_DEPLOY_TOKEN", "tls_key_file": "k.pem"},
                            "list": [{"api_key": REDACTED, "keep": 1}],
                            "policy": {"max_tokens": 24, "keypoint_tokens": True}}
    assert redact_overrides(["db.password=hunter2", "train.steps=3", "+x.secret=z"]) == [
        "db.password=<redacted>", "train.steps=3", "+x.secret=<redacted>"]


def test_mlflow_params_and_checkpoint_configs_carry_no_secret(tmp_path, ckpt):
    import json

    from mlflow.tracking import MlflowClient
    from robo_testing import config

    from robo import tracking
    from robo.stage import Stage

    cfg = config(tmp_path, f"tracking.uri=sqlite:///{tmp_path / 'store.db'}", "tracking.enabled=true")
    stage = Stage("probe", "a test stage", params=["deploy"])

    @stage.run
    def run(view):
        tracking.log_params({"deploy.api_key": "leaked?", "deploy.port": 8000})
        return {}

    stage.execute(cfg, tmp_path)
    client = MlflowClient(f"sqlite:///{tmp_path / 'store.db'}")
    (run_,) = client.search_runs([client.get_experiment_by_name(cfg.tracking.experiment).experiment_id])
    assert run_.data.params["deploy.api_key"] == "<redacted>" and run_.data.params["deploy.port"] == "8000"
    assert run_.data.params["deploy.token_env"] == "ROBO_DEPLOY_TOKEN"
    from robo.train.checkpoint import load_policy, save_checkpoint

    policy = load_policy(ckpt["bc"])
    save_checkpoint(tmp_path / "c", policy, stats=_stats(policy), fps=30, step=1,
                    train={"steps": 1, "secret": "not this"})
    assert json.loads((tmp_path / "c" / "config.json").read_text())["train"] == {"steps": 1, "secret": "<redacted>"}


def _stats(policy):
    from deploy_helpers import OBSTACLE, stats_for

    return stats_for(OBSTACLE)


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    return certificates(tmp_path_factory.mktemp("certs"))


def test_over_tls_the_client_checks_the_servers_certificate(ckpt, certs):
    from robo.deploy.server import tls_context

    server = Running(ckpt["bc"], tls=tls_context(str(certs["cert"]), str(certs["key"])))
    try:
        good = PolicyClient("127.0.0.1", server.port, tls_ca_file=str(certs["ca"]))
        assert good.uri.startswith("wss://") and good.connect()["policy"] == "bc"
        assert good.infer(obs())["actions"].shape[1] == 2
        good.close()
        with pytest.raises(ssl.SSLCertVerificationError):
            PolicyClient("127.0.0.1", server.port, tls_ca_file=str(certs["other_ca"])).connect()
        with pytest.raises(Exception):  # noqa: B017 - plain ws:// to a TLS server: no handshake
            PolicyClient("127.0.0.1", server.port, timeout_s=3).connect()
    finally:
        server.close()
    with pytest.raises(RoboError, match="tls_cert_file .* cannot load them"):
        tls_context(str(certs["ca"]), str(certs["cert"]))  # a certificate where the key should be


def test_openpis_client_still_speaks_plain_ws_on_loopback(serving):
    from openpi_client.websocket_client_policy import WebsocketClientPolicy

    server = serving("bc")
    assert WebsocketClientPolicy("127.0.0.1", server.port).infer(obs())["actions"].shape[1] == 2


@pytest.mark.parametrize(("request_", "says"), [
    (obs(task="x" * 1001), "error: too_long: task: 1001 characters, the most this server takes is 1000"),
    (obs(task=["not", "text"]), "error: bad_request: task: expected a string"),
    (obs(**{"robo.timestep": 1.5}), "error: bad_request: robo.timestep: expected a non-negative int"),
    (obs(**{"robo.timestep": -3}), "error: bad_request: robo.timestep: expected a non-negative int"),
    (obs(**{"robo.id": "seven"}), "error: bad_request: robo.id: expected a non-negative int"),
    (obs(**{"robo.prefix": np.zeros((3, 2), np.float32), "robo.delay": 99}),
     "error: bad_request: robo.delay: expected an int in [0, "),
    (obs(**{"robo.prefix": np.full((3, 2), np.inf, np.float32)}), "error: bad_request: robo.prefix: not finite"),
    (obs(**{"robo.prefix": np.zeros((3, 5), np.float32)}), "error: bad_request: robo.prefix: expected (n, 2)"),
    (obs(**{"robo.prefix": np.zeros((99, 2), np.float32)}), "error: bad_request: robo.prefix: expected (n, 2)"),
])
def test_every_robo_field_is_checked_and_answered_with_a_short_code(serving, request_, says):
    server = serving("diffusion")  # real-time chunking: it reads robo.prefix and robo.delay
    client = PolicyClient("127.0.0.1", server.port)
    client.connect()
    with pytest.raises(ServerError) as err:
        client.infer(request_)
    assert str(err.value).startswith(says), str(err.value)
    assert client.infer(obs())["actions"].shape[1] == 2  # the connection serves on


def test_a_connection_that_only_sends_junk_is_closed_and_the_next_one_served(serving):
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    from robo.deploy.server import BACKOFF_MAX_S, BACKOFF_S, MAX_STRIKES

    server = serving("bc")
    with connect(f"ws://127.0.0.1:{server.port}") as ws:
        ws.recv()
        t0 = time.monotonic()
        for _ in range(MAX_STRIKES - 1):  # one short of the limit, then a good request resets the count
            ws.send(b"junk")
            assert ws.recv().startswith("error: bad_frame: ")
        ws.send(protocol.pack(obs()))
        assert isinstance(ws.recv(), bytes)
        # each bad frame in a row made the next read wait twice as long (junk is slowed to a trickle)
        waits = sum(min(BACKOFF_MAX_S, BACKOFF_S * 2 ** k) for k in range(MAX_STRIKES - 1))
        assert time.monotonic() - t0 >= waits > 0.5
        t0 = time.monotonic()
        ws.send(protocol.pack(obs()))
        assert isinstance(ws.recv(), bytes) and time.monotonic() - t0 < BACKOFF_MAX_S  # reset: no wait
        for _ in range(MAX_STRIKES):
            ws.send(b"junk")
            assert ws.recv().startswith("error: bad_frame: ")
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=5)
    assert closed.value.rcvd.code == 1008 and f"{MAX_STRIKES} bad requests" in closed.value.rcvd.reason
    client = PolicyClient("127.0.0.1", server.port)
    client.connect()
    assert client.infer(obs())["actions"].shape[1] == 2


def test_an_inference_failure_says_internal_and_keeps_its_details_in_the_servers_log(ckpt):
    logged = []
    server = Running(ckpt["bc"], log=logged.append)
    try:
        server.server.scheduler.work = lambda checked: (_ for _ in ()).throw(RuntimeError("secret internals"))
        client = PolicyClient("127.0.0.1", server.port)
        client.connect()
        with pytest.raises(ServerError) as err:
            client.infer(obs())
        assert str(err.value) == "error: internal: inference failed (the server's log says why)"
        assert logged == ["inference failed for a request: RuntimeError: secret internals"]
    finally:
        server.close()


def test_past_max_connections_the_next_is_refused_until_one_closes(ckpt):
    server = Running(ckpt["bc"], max_connections=2)
    try:
        first, second = (PolicyClient("127.0.0.1", server.port) for _ in range(2))
        first.connect(), second.connect()
        with pytest.raises(Exception, match="503"):
            PolicyClient("127.0.0.1", server.port).connect()
        first.close()
        deadline = time.monotonic() + 5
        while server.server.open > 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        third = PolicyClient("127.0.0.1", server.port)
        assert third.connect()["policy"] == "bc" and third.infer(obs())["actions"].shape[1] == 2
        with urllib.request.urlopen(f"http://127.0.0.1:{server.port}/healthz", timeout=5) as r:
            assert r.status == 200  # health answers whatever the load
        assert server.server.refused == 1
    finally:
        server.close()


def test_the_instruction_cache_keeps_the_most_recent_ones(monkeypatch):
    from robo.policy import language

    monkeypatch.setattr(language, "CACHE_SIZE", 20)
    encoder = language.LanguageEncoder("all-MiniLM-L6-v2")
    for i in range(30):
        encoder([f"go to waypoint {i}", "go left"])  # "go left" used all along: kept
    assert len(encoder._cache) == 20 and "go left" in encoder._cache
    assert "go to waypoint 0" not in encoder._cache and "go to waypoint 29" in encoder._cache
