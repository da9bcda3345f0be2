"""The tiny twin, generated once for the synth tests."""

import pytest

from webcam3d.synth import generate_twin

from .common import tiny_spec


@pytest.fixture(scope="package")
def tiny_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    manifest = generate_twin(tiny_spec(), out, seed=3, progress=False)
    return out, manifest
