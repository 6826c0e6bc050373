"""Fixtures shared by every test folder."""

from __future__ import annotations

from pathlib import Path

import pytest
from robo_testing import copy_project


@pytest.fixture
def project(tmp_path: Path) -> Path:
    return copy_project(tmp_path / "project")
