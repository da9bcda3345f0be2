"""Validation of twin specs: clear errors for bad names, fields, cameras, kinds and times."""

from __future__ import annotations

import dataclasses

import pytest

from webcam3d.synth import build_world, resolve_spec

from .common import tiny_spec


def test_spec_errors():
    with pytest.raises(ValueError, match="unknown twin"):
        resolve_spec("atlantis")
    with pytest.raises(ValueError, match="unknown spec field"):
        resolve_spec("croatia", frobnicate=1)
    spec = tiny_spec()
    bad = dataclasses.replace(spec, cameras=(dataclasses.replace(spec.cameras[0], name="cam 0"), spec.cameras[1]))
    with pytest.raises(ValueError, match="bad camera name"):
        resolve_spec(bad)
    dup = dataclasses.replace(spec, cameras=(spec.cameras[0], spec.cameras[0]))
    with pytest.raises(ValueError, match="duplicate camera"):
        resolve_spec(dup)
    strong = dataclasses.replace(spec, cameras=(dataclasses.replace(spec.cameras[0], k=-3.0), spec.cameras[1]))
    with pytest.raises(ValueError, match="too strong"):
        resolve_spec(strong)
    with pytest.raises(ValueError, match="fps"):
        resolve_spec(dataclasses.replace(spec, cameras=(dataclasses.replace(spec.cameras[0], fps=0.0), spec.cameras[1])))
    with pytest.raises(ValueError, match="unknown kind"):
        resolve_spec(dataclasses.replace(spec, objects=(dataclasses.replace(spec.objects[0], kind="dragon"),)))
    with pytest.raises(ValueError, match="material"):
        resolve_spec(dataclasses.replace(spec, surfaces=(dataclasses.replace(spec.surfaces[0], material="lava"),)))
    with pytest.raises(ValueError, match="do not overlap in time"):
        build_world(dataclasses.replace(spec, cameras=(spec.cameras[0], dataclasses.replace(spec.cameras[1], t0=100.0))))
    with pytest.raises(ValueError, match="duration"):
        resolve_spec(spec, duration=-1)
