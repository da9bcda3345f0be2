"""Synthetic scenes shared by the sync tests."""

import pytest

from .synthetic_sync import scene


@pytest.fixture(scope="module")
def data():
    return scene(seed=0, offset_s=37.37)


@pytest.fixture(scope="module")
def data_few():
    """Few simultaneous objects: the trajectory-only mode (no static F) needs a correct-pair
    fraction of the pooled correspondences of roughly 1 / (tracks of b visible at once) >= 0.2."""
    return scene(seed=0, n_common=4, n_extra=1, offset_s=-23.71)
