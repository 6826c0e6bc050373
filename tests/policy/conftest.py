"""Fixtures of the policy tests."""

from __future__ import annotations

import os

import pytest
import torch


@pytest.fixture(autouse=True)
def one_thread():
    # the machine is shared and small nets gain nothing from threads; ROBO_TEST_THREADS=2 runs the
    # learning tests on two, to check their figures do not hinge on the thread count
    torch.set_num_threads(int(os.environ.get("ROBO_TEST_THREADS", "1")))
