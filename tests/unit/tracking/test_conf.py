"""Tests of webcam3d.tracking.conf: presets, checks, the config schema."""

from __future__ import annotations

from pathlib import Path

import pytest

from webcam3d.tracking import CONFS, TrackerConf, make_conf

REPO = Path(__file__).resolve().parents[3]


def test_presets_and_conf():
    assert set(CONFS) == {"mog2", "knn", "gauss", "csrt"}
    assert make_conf("knn").method == "knn"
    assert make_conf({"preset": "csrt", "max_gap": 3}).max_gap == 3
    assert make_conf({"method": "csrt"}).min_area == CONFS["csrt"]["min_area"]
    assert make_conf(None) == TrackerConf()
    with pytest.raises(ValueError, match="unknown tracking options"):
        make_conf({"bogus": 1})
    with pytest.raises(ValueError, match="unknown tracking preset"):
        make_conf("yolo")
    with pytest.raises(ValueError, match="scale"):
        TrackerConf(scale=0)
    with pytest.raises(Exception):
        TrackerConf().scale = 0.5  # frozen


def test_config_schema_lists_every_option():
    import yaml
    from dataclasses import fields

    schema = yaml.safe_load((REPO / "workflow/schemas/config.schema.yaml").read_text())
    keys = set(schema["definitions"]["tracking"]["properties"])
    assert keys == {f.name for f in fields(TrackerConf)} | {"preset", "scene"}  # scene: resolved by webcam3d.config
