"""Fixtures of the tracking tests."""

from __future__ import annotations

import pytest

from .helpers import make_video


@pytest.fixture(scope="module")
def two_discs(tmp_path_factory):
    p = tmp_path_factory.mktemp("v") / "two.mp4"
    gt = make_video(p)
    return p, gt
