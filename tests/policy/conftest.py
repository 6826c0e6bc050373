"""Fixtures of the policy tests."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)  # the machine is shared; small nets gain nothing from threads
