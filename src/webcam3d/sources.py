"""What a camera supplies: images (a video) or only tracks (a table of 2D positions with
width, height and fps). A camera without images takes part in tracking, synchronisation and
reconstruction from its tracks; the image stages (frames and background, single-view
calibration, static matching and what rests on it: verification and two-view calibration)
do not run for it, and their records, tables and reports carry the status `NO_IMAGES`.

Kept free of heavy imports: the workflow reads it at parse time."""

from __future__ import annotations

from collections.abc import Mapping

NO_IMAGES = "no images (tracks only)"
"""Status of an image stage of a camera, or of a pair with such a camera, that supplies only tracks."""


def has_images(camera: Mapping) -> bool:
    """Whether a camera entry ({video | tracks, ...}, or its camera.json record) has images."""
    if "images" in camera:  # camera.json records say it themselves
        return bool(camera["images"])
    return bool(camera.get("video"))


def tracks_only(cameras: Mapping[str, Mapping]) -> list[str]:
    """The cameras (sorted names) of {name: camera entry} that supply only tracks."""
    return sorted(n for n, c in cameras.items() if not has_images(c))


def pair_without_images(pair: str, cameras: Mapping[str, Mapping]) -> list[str]:
    """The cameras of pair `a__b` that supply only tracks (empty: the pair has images)."""
    a, _, b = pair.partition("__")
    return [c for c in (a, b) if not has_images(cameras[c])]


def no_images_reason(cams: list[str], what: str) -> str:
    """One line for a record whose stage did not run: which cameras lack images, what was skipped."""
    verb = "supplies" if len(cams) == 1 else "supply"
    return f"{', '.join(cams)} {verb} only tracks: no image {what}"
