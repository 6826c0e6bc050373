"""Small synthetic datasets shared by the dataset tests (32x32 images, a few short episodes)."""

from __future__ import annotations

import shutil

import pytest

from robo.dataset.synthetic import make_dataset


@pytest.fixture(scope="session")
def base_dataset(tmp_path_factory):
    """3 episodes x 20 frames, two cameras, two tasks; never modify it (use `dataset`)."""
    root = tmp_path_factory.mktemp("base") / "ds"
    return make_dataset(root, episodes=3, frames=[20, 15, 20], size=32, tasks=("reach", "push"))


@pytest.fixture
def dataset(base_dataset, tmp_path):
    """A private copy of the base dataset that a test may corrupt."""
    dst = tmp_path / "ds"
    shutil.copytree(base_dataset, dst)
    return dst
