"""The nine presets: the paper's traits, checked analytically (paths and static ray casts),
without rendering video."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from webcam3d.synth import TWINS, build_world, objects_in_both, spec_from_dict, twin_cameras
from webcam3d.synth.generate import control_points


PAPER = {  # Table 1 of the paper: fps pair and object kinds
    "croatia": ((15, 10), {"pedestrian"}),
    "newyork": ((30, 25), {"ship", "plane"}),
    "timesq": ((29, 29), {"pedestrian", "car"}),
    "aalshav": ((20, 18), {"ship"}),
    "branhot": ((15, 15), {"ship", "bike"}),
    "branpor": ((20, 15), {"ship"}),
    "rottpor": ((25, 15), {"ship"}),
    "texair": ((10, 10), {"jet"}),
    "lauwhav": ((20, 20), {"ship"}),
}


def test_presets_match_the_paper():
    assert set(TWINS) == set(PAPER)
    for name, spec in TWINS.items():
        fps, kinds = PAPER[name]
        assert tuple(c.fps for c in spec.cameras) == fps, name
        assert {g.kind for g in spec.objects} == kinds, name
        assert twin_cameras(name) == ["cam0", "cam1"]
        # own resolution, focal, k, pose per camera; offsets in seconds, not integer frames
        a, b = spec.cameras
        assert (a.width, a.height, a.f, a.k) != (b.width, b.height, b.f, b.k)
        dt = b.t0 - a.t0
        assert abs(dt * b.fps - round(dt * b.fps)) > 0.05 and abs(dt * a.fps - round(dt * a.fps)) > 0.05, name
        d = dataclasses.asdict(spec)
        assert spec_from_dict(json.loads(json.dumps(d))) == spec
    assert TWINS["croatia"].cameras[0].k <= -0.4
    f = sorted(c.f for c in TWINS["texair"].cameras)
    assert 8 <= f[1] / f[0] <= 12
    f = sorted(c.f for c in TWINS["newyork"].cameras)
    assert f[1] / f[0] >= 2.5


@pytest.mark.parametrize("name", sorted(TWINS))
def test_preset_objects_visible_in_both_and_control_points(name):
    spec = TWINS[name]
    world = build_world(spec, seed=0)
    assert objects_in_both(world) >= spec.min_objects_both
    assert spec.min_objects_both >= (15 if name == "newyork" else 20)
    X, uvs = control_points(world, spec.control_points, np.random.default_rng(0))
    assert len(X) == 20
    for (cam, _, _), uv in zip(world.cams, uvs):
        assert cam.in_image(uv, margin=5).all()
