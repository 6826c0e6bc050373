"""Fixtures of the deploy tests: untrained tiny policies (weights do not matter to the
transport), a calibrated sim robot, servers on free loopback ports."""

from __future__ import annotations

import pytest
from deploy_helpers import CAMERAS, OBSTACLE, Running, checkpoint
from robo_testing import config, run_stage


@pytest.fixture(scope="session")
def ckpt(tmp_path_factory):
    root = tmp_path_factory.mktemp("ckpt")
    return {"diffusion": checkpoint(root / "diffusion", "diffusion", OBSTACLE, cameras=[]),
            "bc": checkpoint(root / "bc", "bc", OBSTACLE, cameras=[]),
            "cameras": checkpoint(root / "cameras", "bc", CAMERAS)}


@pytest.fixture
def serving(ckpt):
    servers = []

    def start(name="diffusion", **kw):
        s = Running(ckpt[name], **kw)
        servers.append(s)
        return s

    yield start
    for s in servers:
        s.close()


@pytest.fixture(scope="session")
def robot_cfg(tmp_path_factory):
    """A calibrated obstacle robot's config (episodes long enough to kill a server mid-way)."""
    tmp = tmp_path_factory.mktemp("robot")
    cfg = config(tmp, "env=obstacle", "env.episode_seconds=6", "env.terminate_on_collision=false")
    run_stage("calibrate", cfg)
    return cfg, tmp / "cal"
