"""A pair's input files and the calibration glue: which pixels the tracks are synchronised in
(raw, undistorted with the single-view calibrations or with the two-view calibration), which
static F goes with them, and the static homography of the verified matches."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from webcam3d.camera import Intrinsics
from webcam3d.sync.conf import SyncConf

Array = np.ndarray
PathLike = str | os.PathLike


@dataclass(frozen=True)
class PairInputs:
    """Input files of one pair's sync: TRACKS tables and camera.json (fps, width, height) per
    camera; optional (None) verified-match JSON (F, status "ok" = reliable, frame "distorted" /
    "undistorted") and its matches table (xa, ya, xb, yb in distorted px; default: the JSON's
    sibling .parquet), calib_single.json per camera and calib_two_view.json. use_calibration /
    use_two_view: whether the single-view / two-view calibrations may undistort the tracks.
    tracks_only: the cameras of the pair that supply only tracks (no images: no static F or
    calibration from images exists for the pair; the tracks are used as they are)."""

    tracks_a: PathLike
    tracks_b: PathLike
    camera_a: PathLike
    camera_b: PathLike
    verified: PathLike | None = None
    verified_matches: PathLike | None = None
    calib_a: PathLike | None = None
    calib_b: PathLike | None = None
    calib_two_view: PathLike | None = None
    use_calibration: bool = True
    use_two_view: bool = True
    tracks_only: tuple[str, ...] = ()


@dataclass(frozen=True)
class PairPixels:
    """The pixels a pair is synchronised in: intrinsics ia, ib (or None), the static F in those
    pixels (or None), whether the tracks are undistorted with ia, ib, the undistortion source
    ("calib_single", "calib_two_view" or "none") and a note on the static F."""

    ia: Intrinsics | None
    ib: Intrinsics | None
    F: Array | None
    undistort: bool
    source: str
    note: str


def pair_pixels(inp: PairInputs, ja: dict, jb: dict) -> PairPixels:
    """Pixels and static F of a pair (ja, jb: the camera.json records), in order of preference:
    1. both calib_single ok (use_calibration): tracks undistorted with them, with the verified F
       when it is in "undistorted" pixels (the verification stage used the same calibrations);
       a verified F in "distorted" pixels is used with the raw tracks;
    2. else, with use_two_view and a usable two-view record (two_view_undistortion): tracks
       undistorted with its k_a / k_b, its F as the static F (the verified F in distorted pixels
       does not fit distorted trajectories when |k| is large);
    3. else raw distorted pixels, with the verified F when it is in "distorted" pixels.
    Whatever the static F, the trajectory models vet it (SyncConf.check_static)."""
    from webcam3d import io
    from webcam3d.sources import NO_IMAGES, no_images_reason
    from webcam3d.verification import usable_F

    if inp.tracks_only:
        return PairPixels(None, None, None, False, "none",
                          f"{NO_IMAGES}: {no_images_reason(list(inp.tracks_only), 'for a static F or calibration')}")
    ia = _intrinsics_from_calib(inp.calib_a, ja) if inp.use_calibration else None
    ib = _intrinsics_from_calib(inp.calib_b, jb) if inp.use_calibration else None
    have_calib = ia is not None and ib is not None
    F, undistort, source = None, have_calib, "calib_single" if have_calib else "none"
    note = "no static F given"
    two_note = ""
    v = io.read_json(inp.verified) if inp.verified else None
    if not have_calib and inp.use_two_view and inp.calib_two_view:
        sizes = ((int(ja["width"]), int(ja["height"])), (int(jb["width"]), int(jb["height"])))
        ta2, tb2, F2, two_note = two_view_undistortion(io.read_json(inp.calib_two_view), sizes)
        if ta2 is not None:
            ia, ib, F, undistort, source = ta2, tb2, F2, True, "calib_two_view"
            note = f"undistorted with {inp.calib_two_view}: {two_note}"
    if source != "calib_two_view" and v is not None:
        frame = v.get("frame", "distorted")
        # any F of reliable matches, whatever its f_status: sync vets a static F itself (check_static)
        Fv = usable_F(v, allow=("ok", "degenerate", "unstable", "none"))
        if Fv is None:
            note = f"static F of {inp.verified} not used: status {v.get('status')} ({v.get('reason', '')})"
        elif frame == "undistorted" and not have_calib:
            note = f"static F of {inp.verified} not used: it is in undistorted pixels and no calibration is available"
        else:
            F = Fv
            undistort = frame == "undistorted"
            source = "calib_single" if undistort else "none"
            note = f"static F from {inp.verified} ({frame} pixels)"
        if two_note:
            note += f"; two-view calibration not used: {two_note}"
    return PairPixels(ia, ib, F, undistort, source, note)


def pair_homography(inp: PairInputs, px: PairPixels, conf: SyncConf) -> tuple[Array | None, str]:
    """The static homography of the verified matches (static_homography) in the pixels px, for
    the plane + parallax model; only with undistorted tracks. (H or None, note)."""
    H, h_note = None, "no verified matches"
    verified_matches = inp.verified_matches
    if verified_matches is None and inp.verified:
        cand = Path(inp.verified).with_suffix(".parquet")
        verified_matches = cand if cand.is_file() else None
    if verified_matches is not None and conf.parallax:
        if not px.undistort:
            h_note = "static homography not used: tracks in distorted pixels (no calibration)"
        else:
            m = pd.read_parquet(verified_matches)
            H, _, h_note = static_homography(px.ia.undistort_pixels(m[["xa", "ya"]].to_numpy(float)),
                                             px.ib.undistort_pixels(m[["xb", "yb"]].to_numpy(float)), conf)
    return H, h_note


def _intrinsics_from_calib(path, camera_json: dict):
    """Intrinsics of a calib_single.json (status ok) via webcam3d.verification, else None."""
    from webcam3d import io
    from webcam3d.verification import intrinsics_from_calib

    if not path:
        return None
    return intrinsics_from_calib(io.read_json(path), (int(camera_json["width"]), int(camera_json["height"])))


def two_view_undistortion(rec: dict | None, sizes: tuple[tuple[int, int], tuple[int, int]]):
    """Undistortion of both cameras and the static F from a calib_two_view.json record.

    Two-view calibration estimates F jointly with one division parameter per camera; its F acts
    on x = c + (p - c) / (1 + k_pix |p - c|^2) (webcam3d.calib.two_view), which does not depend
    on the focal. The focal is often unreliable or impossible (status "unreliable" or "failed",
    "F and distortions kept") while k_pix is good, so the record is used whenever F and both
    k_pix are finite and F has at least the calibration's min_inliers, whatever its status and
    focal: each camera becomes Intrinsics(f = a focal guess, cx, cy, k = k_pix f^2), whose
    undistort_pixels is exactly that map for any f (the guess is the record's focal when finite,
    else the scale max(width, height) / 2). sizes: ((width_a, height_a), (width_b, height_b)).
    When one homography explains more than the calibration's max_homography_fraction of the
    static matches, F is ill-conditioned for points off that plane (the trajectories): F is
    then None and only the undistortion is returned.
    Returns (Intrinsics a, Intrinsics b, F [3 x 3] or None, note) or (None, None, None, reason)."""
    if not rec:
        return None, None, None, "no two-view calibration given"
    min_inl = int((rec.get("conf") or {}).get("min_inliers", 30))
    if rec.get("F") is None or int(rec.get("n_inliers") or 0) < min_inl:
        return None, None, None, (f"two-view calibration status {rec.get('status')} ({rec.get('reason', '')}): "
                                  f"no F with >= {min_inl} inliers")
    try:
        F = np.asarray(rec["F"], float).reshape(3, 3)
        out = []
        for side, (w, h) in zip("ab", sizes):
            kp, cx, cy = (float(rec[f"{x}_{side}"]) for x in ("k_pix", "cx", "cy"))
            f = rec.get(f"f_{side}")
            f = float(f) if f is not None and np.isfinite(float(f)) and float(f) > 0 else max(w, h) / 2.0
            if not np.isfinite([kp, cx, cy]).all():
                raise ValueError(f"k_pix_{side} = {kp}")
            out.append(Intrinsics(int(w), int(h), f, cx, cy, kp * f * f))
    except (KeyError, TypeError, ValueError) as e:
        return None, None, None, f"two-view calibration unusable: {e}"
    if not np.all(np.isfinite(F)):
        return None, None, None, "two-view calibration F is not finite"
    note = (f"two-view calibration ({rec.get('status')}): k_pix_a {out[0].k / out[0].f ** 2:.3g}, "
            f"k_pix_b {out[1].k / out[1].f ** 2:.3g} /px^2, {rec.get('n_inliers')} inliers")
    hf, hmax = rec.get("homography_fraction"), (rec.get("conf") or {}).get("max_homography_fraction", 0.85)
    if hf is not None and np.isfinite(float(hf)) and float(hf) > float(hmax):
        # a (nearly) planar or distant static scene: F is ill-conditioned off that plane and
        # would confidently pick a wrong offset; keep only the distortions
        return out[0], out[1], None, note + (f"; its F not used: one homography explains {float(hf):.0%} of the "
                                              f"static matches (> {float(hmax):.0%}), F ill-conditioned")
    return out[0], out[1], F, note + "; its F as the static F"


def static_homography(xa: Array, xb: Array, conf: SyncConf = SyncConf()) -> tuple[Array | None, int, str]:
    """Homography x_b ~ H x_a of the static matches xa, xb [N x 2] (same pixels as the tracks) by
    MAGSAC++ (static_H_px, seeded); (H, n_inliers, note), H None below static_H_min_inliers.
    The plane it belongs to need not hold the trajectories: F = [e_b]_x H holds for any point."""
    if len(xa) < max(conf.static_H_min_inliers, 4):
        return None, 0, f"{len(xa)} static matches < {conf.static_H_min_inliers}"
    from webcam3d.verification import homography_support

    H, inl = homography_support(np.asarray(xa, np.float64), np.asarray(xb, np.float64), conf.static_H_px, conf.seed,
                                max_iters=5000, confidence=0.999)
    if H is None or not np.all(np.isfinite(H)):
        return None, 0, "no homography fits the static matches"
    n = int(inl.sum())
    note = f"static homography: {n}/{len(xa)} matches within {conf.static_H_px} px"
    if n < conf.static_H_min_inliers:
        return None, n, note + f" (< {conf.static_H_min_inliers}: not used)"
    return H, n, note
