"""Synthetic twins of the paper's nine webcam datasets, rendered as real videos with exact
ground truth.

API (called by the workflow's rules/synth.smk):
- `TWINS: dict[str, TwinSpec]`: the nine presets (frozen dataclasses; `dataclasses.asdict`
  is JSON-able, `spec_from_dict` inverts it).
- `twin_cameras(name) -> list[str]`: camera names, e.g. ["cam0", "cam1"].
- `generate_twin(name, out_dir, seed=0, duration=None, **overrides) -> dict` writes
  `<cam>.mp4`, `background_<cam>.png` (object- and noise-free render), `control_points.csv`,
  `manifest.json`, and `ground_truth/` (cameras.json in the DESIGN.md format, objects.parquet,
  visibility.parquet, points3d.parquet); returns the manifest.

Scene: piecewise-planar (ground, water, facades with windows, billboards), sky with a cloud
layer and haze, rendered per sub-pixel ray through exact SIMPLE_DIVISION cameras (COLMAP
pixel convention). Objects (pedestrians, cars, bikes, ships, planes, jets) move along smooth
paths and are ray-cast per frame inside their projected boxes with a z-buffer.
"""

from webcam3d.synth.presets import TWINS, resolve_spec, twin_cameras
from webcam3d.synth.spec import CameraSpec, ObjectGroup, SkySpec, Surface, TwinSpec, spec_from_dict, validate_spec

_RENDERING = {"build_world", "generate_twin", "objects_in_both"}


def __getattr__(name: str):
    """The rendering API loads on first use (cv2, pandas, ...), so that reading the presets
    (the workflow does, at parse time, for every run) stays cheap."""
    if name in _RENDERING:
        from webcam3d.synth import generate

        return getattr(generate, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "TWINS",
    "CameraSpec",
    "ObjectGroup",
    "SkySpec",
    "Surface",
    "TwinSpec",
    "build_world",
    "generate_twin",
    "objects_in_both",
    "resolve_spec",
    "spec_from_dict",
    "twin_cameras",
]
