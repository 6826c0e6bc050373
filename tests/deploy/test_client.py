"""The robot side: no torch, the control loop against a live server, faults, merging, RTC."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import torch
from deploy_helpers import OBSTACLE, Running, checkpoint

from robo.deploy.client import AGGREGATES, Channel, LoopOptions, PolicyClient, drive

# control loops against a live server at the task's rate: they run after the parallel part of the
# suite, on a machine that does nothing else (README, "Run the tests")
pytestmark = pytest.mark.realtime


def test_the_client_needs_no_torch():
    code = ("import sys, robo.deploy.client, robo.robot, robo.env; "
            "print('torch' in sys.modules, 'lightning' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_merging_functions():
    old, new = np.array([1.0, 1.0]), np.array([2.0, 0.0])
    assert np.allclose(AGGREGATES["weighted_average"](old, new), [1.7, 0.3])
    assert np.array_equal(AGGREGATES["latest_only"](old, new), new)
    assert np.allclose(AGGREGATES["average"](old, new), [1.5, 0.5])
    assert np.array_equal(AGGREGATES["conservative"](old, new), old)


def robot(robot_cfg):
    from robo.env import make_env
    from robo.robot import make_robot

    cfg, cal = robot_cfg
    env = make_env(cfg.env)
    arm = make_robot(cfg.robot, env, str(cal))
    arm.connect()
    return env, arm


def test_an_async_episode_never_waits_once_running(serving, robot_cfg):
    server = serving("diffusion")
    env, arm = robot(robot_cfg)
    client = PolicyClient("127.0.0.1", server.port)
    meta = client.connect()
    channel = Channel(client).start()
    arm.reset(seed=5)
    log = drive(arm, channel, meta, LoopOptions(fps=env.fps, seed=5))
    channel.close()
    assert len(log.actions) == env.max_steps and log.requests >= len(log.actions) // meta["chunk_length"]
    # untrained: it never reaches the goal, so all 180 ticks run. Measured over 8 runs on the 2-core
    # machine with the whole CI suite running beside it: held 0, 0, 0, 1, 0, 0, 0, 2 ticks (a
    # scheduler hiccup; server and client share one process here) and the first reply, which pays the
    # model's cold first inference, after 1-3 ticks. A sync client holds ~3 ticks per chunk (below).
    assert log.held_steps <= 3, log.held_steps
    assert log.startup_ticks <= 4, (log.startup_ticks, meta["chunk_length"])


def test_a_killed_server_the_arm_holds_then_resumes_with_a_new_one(ckpt, robot_cfg):
    """Kill the server mid-episode: the queued actions run out, the arm holds its last commanded
    position (never an old action again), and once a new server is up on the port the client
    re-handshakes (within 2 s) and the episode goes on."""
    first = Running(ckpt["diffusion"])
    port = first.port
    env, arm = robot(robot_cfg)
    client = PolicyClient("127.0.0.1", port)
    meta = client.connect()
    channel = Channel(client, deadline_s=0.5).start()
    holds: list[str] = []
    arm.reset(seed=7)
    result = {}
    runner = threading.Thread(target=lambda: result.update(log=drive(arm, channel, meta, LoopOptions(fps=env.fps),
                                                                      on_hold=holds.append)))
    runner.start()
    time.sleep(1.0)
    first.close()
    killed = time.monotonic()
    time.sleep(1.5)
    second = Running(ckpt["diffusion"], port=port)
    up = time.monotonic()
    deadline = up + 2.0
    while time.monotonic() < deadline and not second.server.served:
        time.sleep(0.02)
    assert second.server.served, "the client did not come back within 2 s of the new server"
    back = time.monotonic() - up
    runner.join(30)
    second.close()
    channel.close()
    log = result["log"]
    ids = np.asarray(log.chunk_of_step)
    held = np.flatnonzero(ids == -1)
    held = held[held > 5]
    assert len(held) > 10, "the arm never held"
    assert any("holding position" in h for h in holds) and any("resuming" in h for h in holds)
    for tick in held:  # holding sends the last commanded position again, nothing older
        assert np.allclose(log.actions[tick], log.actions[tick - 1], atol=2e-3)
    assert (ids[held[-1]:] >= 0).any()  # actions again after the new server came up
    assert channel.reconnects >= 1 and back < 2.0 and killed < up


def test_sync_mode_waits_for_each_chunk_and_executes_n_action_steps(serving, robot_cfg):
    server = serving("diffusion", extra_latency_ms=100)
    env, arm = robot(robot_cfg)
    client = PolicyClient("127.0.0.1", server.port)
    meta = client.connect()
    channel = Channel(client).start()
    arm.reset(seed=3)
    log = drive(arm, channel, meta, LoopOptions(mode="sync", fps=env.fps))
    channel.close()
    runs = np.split(np.asarray(log.chunk_of_step), np.flatnonzero(np.diff(log.chunk_of_step)) + 1)
    executed = [len(r) for r in runs if r[0] >= 0]
    assert executed and max(executed) == meta["robo"]["n_action_steps"]
    assert log.held_steps >= 2 * (len(executed) - 1)  # ~3 ticks of waiting for each chunk


@pytest.mark.parametrize("guidance", ["estimate", "gradient"])
@pytest.mark.parametrize("name", ["flow", "diffusion"])
def test_real_time_chunking_freezes_the_executed_prefix_and_continues_it(name, guidance, tmp_path):
    from robo.train.checkpoint import load_policy

    torch.manual_seed(0)
    policy = load_policy(checkpoint(tmp_path / name, name, OBSTACLE, cameras=[]))
    obs = {"observation.state": torch.zeros(1, 2, 4)}
    prefix = torch.linspace(-0.5, 0.5, 6)[None, :, None].expand(1, 6, 2).contiguous()  # the chunk is 7
    free = policy.predict_action_chunk(obs, torch.Generator().manual_seed(0))
    guided = policy.predict_guided(obs, prefix, 3, torch.Generator().manual_seed(0), guidance=guidance)
    assert guided.shape == free.shape and torch.equal(guided[:, :3], prefix[:, :3])
    pulled = (guided[:, 3:6] - prefix[:, 3:6]).abs().mean() / (free[:, 3:6] - prefix[:, 3:6]).abs().mean()
    if guidance == "gradient" and name == "flow":  # the rest of the overlap is pulled towards the queue
        assert pulled < 0.5
    if guidance == "estimate":
        # with a denoiser whose clean estimate is always 0, each step's estimate becomes exactly
        # the soft mask's share of the queued action: the chunk ends there
        policy.estimate = lambda k, x, out: torch.zeros_like(x)
        guided = policy.predict_guided(obs, prefix, 3, torch.Generator().manual_seed(0), guidance=guidance)
        target, weights = policy._guide(policy.normalizer.normalize("action", prefix), 3)
        want = policy.normalizer.unnormalize("action", (weights * target)[:, policy.config.n_obs_steps - 1:])
        assert torch.allclose(guided[:, 3:], want[:, 3:], atol=0.02)
        assert 0.4 < weights[0, 4, 0] < 0.6 and weights[0, 7, 0] == 0  # 0.49 right after the frozen three


@contextlib.contextmanager
def cli_server(checkpoint, tmp_path):
    """`robo deploy serve` in its own process, in a copy of the project: (project, port)."""
    import socket

    from robo_testing import copy_project, robo_cmd

    project = copy_project(tmp_path / "p")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen(robo_cmd("deploy", "serve", f"paths.checkpoint={checkpoint}", f"deploy.port={port}",
                                       "tracking.enabled=false"), cwd=project, stderr=subprocess.PIPE, text=True)
    try:
        line = ""
        while "serving" not in line:
            line = server.stderr.readline()
            assert line or server.poll() is None, "the server died"
        yield project, port
        assert server.poll() is None  # clients coming and going never take the server down
    finally:
        server.terminate()
        server.wait(10)


@pytest.mark.parametrize("mode", ["async", "sync"])
def test_deploy_run_against_deploy_serve_through_the_cli(ckpt, robot_cfg, tmp_path, mode):
    """`robo deploy serve` and `robo deploy run`, two real processes."""
    from robo_testing import robo

    _, cal = robot_cfg
    with cli_server(ckpt["diffusion"], tmp_path) as (project, port):
        out = robo("deploy", "run", f"deploy.port={port}", f"deploy.mode={mode}", "deploy.episodes=1",
                   f"paths.calibration={cal}", "env.episode_seconds=1", "tracking.enabled=false", cwd=project)
        assert out.returncode == 0, out.stderr
        assert "success_rate" in out.stdout and "idle_share" in out.stdout
    bad = robo("deploy", "serv", cwd=project)
    assert bad.returncode == 2 and "unknown action 'serv'" in bad.stderr


def test_ctrl_c_holds_the_robot_then_closes_the_sockets(ckpt, robot_cfg, tmp_path):
    """SIGINT during `robo deploy run`: the arm is sent its own position, then the client exits 130."""
    import signal

    from robo_testing import robo_cmd, sigint_default

    _, cal = robot_cfg
    with cli_server(ckpt["diffusion"], tmp_path) as (project, port):
        # an episode that cannot end (no success, no collision, 60 s) before the signal arrives
        endless = ["env.episode_seconds=60", "env.goal_tolerance=1e-6", "env.terminate_on_collision=false"]
        client = subprocess.Popen(robo_cmd("deploy", "run", f"deploy.port={port}", "deploy.episodes=1",
                                           f"paths.calibration={cal}", "deploy.episode_seconds=60", *endless,
                                           "tracking.enabled=false"), cwd=project,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  preexec_fn=sigint_default)
        line = ""
        while "tick" not in line:  # the control loop is running (its hold / resume notes)
            line = client.stderr.readline()
            assert line or client.poll() is None, "the client died"
        time.sleep(1.0)
        client.send_signal(signal.SIGINT)
        _, err = client.communicate(timeout=20)
        assert client.returncode == 130, err
        assert "interrupted: robot holding position" in err
