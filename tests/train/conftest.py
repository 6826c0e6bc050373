"""Fixtures of the training tests: a recorded dataset (state + one camera)."""

from __future__ import annotations

import pytest
import torch

from robo.dataset.synthetic import make_dataset


@pytest.fixture(scope="session")
def recorded(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("train") / "ds", episodes=4, frames=30,
                        cameras=("top",), dim=4, action_dim=2, codec="h264", motion="bimodal")


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)
