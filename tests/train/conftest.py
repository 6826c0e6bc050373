"""Fixtures of the training tests: a recorded dataset (state + one camera)."""

from __future__ import annotations

import pytest
import torch

from robo.train.synthetic import write_dataset


@pytest.fixture(scope="session")
def recorded(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("train") / "ds", episodes=4, length=30, cameras=("top",))


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)
