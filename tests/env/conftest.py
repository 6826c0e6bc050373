"""Fixtures of the sim tests."""

from __future__ import annotations

import pytest


@pytest.fixture
def quiet():
    from robo.console import set_quiet

    set_quiet(True)
    yield
    set_quiet(False)
