import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # scenes.py

from scenes import corner_camera, render_corner  # noqa: E402


@pytest.fixture(scope="module")
def cam():
    return corner_camera(640, 480, f=420.0, k=-0.2)


@pytest.fixture(scope="module")
def image(cam):
    return render_corner(cam)
