"""Calibration stage entry points (file in, file out) for the rules in rules/calibration.smk.

- `main_single`: background.png (+ camera.json) -> calib_single.json, calib_single.png (the figure of
  webcam3d.calib.figure: arcs by vanishing point beside the undistorted image)
- `main_two_view`: verified matches of a pair (falling back to tentative matches with our own
  robust estimation when verification failed) -> calib_two_view.json, undistorted PNGs.
Records are in the COLMAP SIMPLE_DIVISION convention: params = [f, cx, cy, k].

calib_two_view.json (what downstream reads; fields are only ever added):
- `status` ok / unreliable / failed and `reason`; `f_a`, `f_b`, `k_a`, `k_b`, `params_a`,
  `params_b` ([f, cx, cy, k]), `F` (undistorted pinhole pixels), `lam_a/b`, `k_pix_a/b`: the
  product's calibration of the pair.
- `focal_method_a`, `focal_method_b`: where each focal comes from:
  "two_view" (both from F alone, Bougnoux), "single_view" (the camera's own calib_single.json,
  status ok: the anchor), "from_F_given_other" (from F given the other camera's known focal, the
  closed-form singular-value condition on E = K_b^T F K_a, refined on the matches), or null.
  The anchor is used only when the pure two-view focals fail a check (calibration.anchor_single);
  when both exist, a pure result contradicting the anchored one by 3 sigma is unreliable.
- `pure`: the pure two-view result whatever the anchor did: status, reason, f_a, f_b, f_a_std,
  f_b_std, k_a, k_b, lam_a, lam_b, k_pix_a, k_pix_b, F (null when F itself failed);
  `anchored`: the anchored solution and its checks (null without an ok single view).
- `distortion_source_a/b`: "pair" (F with two divisions, or the homography with two divisions
  on planar / distant scenes, see `distortion_source`) or "lines (single view)" (the camera's
  line-based distortion from calib_single.json, adopted because the pair's inliers accept it;
  `line_distortion` has the cost increases).
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import cv2
import numpy as np

from webcam3d import io
from webcam3d.calib.coords import centre_scale
from webcam3d.calib.options import SingleViewConf, TwoViewConf
from webcam3d.calib.figure import label_image, single_view_figure
from webcam3d.calib.single_view import single_view_with_arcs, undistort_image
from webcam3d.calib.two_view import calibrate_two_view
from webcam3d.schemas import MATCHES

log = logging.getLogger(__name__)


def _conf(cls, d: dict | None, seed: int | None = None):
    d = dict(d or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"calibration config: unknown keys {sorted(unknown)} for {cls.__name__}")
    if seed is not None and "seed" not in d:
        d["seed"] = seed
    return cls(**d)


def single_conf(conf: dict | None) -> SingleViewConf:
    conf = conf or {}
    return _conf(SingleViewConf, conf.get("single"), conf.get("seed"))


def two_view_conf(conf: dict | None) -> TwoViewConf:
    """TwoViewConf from the `calibration` section (its `two_view` keys, plus the global seed)."""
    conf = conf or {}
    return _conf(TwoViewConf, conf.get("two_view"), conf.get("seed"))


def _size(camera_json: str | Path | None, image: np.ndarray) -> tuple[int, int]:
    h, w = image.shape[:2]
    if camera_json:
        info = io.read_json(camera_json)
        if (int(info.get("width", w)), int(info.get("height", h))) != (w, h):
            raise io.InputError(f"{camera_json}: size {info.get('width')}x{info.get('height')} differs from the background {w}x{h}")
    return w, h


def main_single(conf: dict | None, background: str | Path, camera_json: str | Path | None,
                output: str | Path, figure: str | Path | None = None) -> Path:
    """Single-view calibration of one camera's background image (and its figure)."""
    img = io.read_image(background)
    _size(camera_json, img)
    sconf = single_conf(conf)
    rec, arcs = single_view_with_arcs(img, sconf)
    rec["camera"] = Path(background).parent.name
    io.write_json(rec, output)
    if figure:
        io.write_image(single_view_figure(img, arcs, rec, sconf), figure)
    return Path(output)


def prefilter(xa: np.ndarray, xb: np.ndarray, size_a: tuple[int, int], size_b: tuple[int, int],
              threshold_frac: float = 0.006, seed: int = 0) -> np.ndarray:
    """Loose distortion-free MAGSAC++ F on raw matches (threshold a fraction of the image
    diagonal, loose enough for strong radial distortion): a mask of plausible matches [N]."""
    if len(xa) < 8:
        return np.zeros(len(xa), bool)
    thr = threshold_frac * float(np.hypot(*size_a) + np.hypot(*size_b)) / 2
    cv2.setRNGSeed(seed)
    _F, mask = cv2.findFundamentalMat(xa.astype(np.float64), xb.astype(np.float64), cv2.USAC_MAGSAC, thr, 0.9999, 20000)
    return np.zeros(len(xa), bool) if mask is None else mask.ravel().astype(bool)


def load_matches(verified: str | Path, verified_json: str | Path | None, tentative: str | Path | None) -> tuple[np.ndarray, np.ndarray, str]:
    """(xa [N x 2], xb [N x 2], source) from the verified matches, or the tentative ones when
    the verification record says status != ok. source is 'verified' or 'tentative'."""
    status = "ok"
    if verified_json and Path(verified_json).is_file():
        status = io.read_json(verified_json).get("status", "ok")
    if status != "ok" and tentative and Path(tentative).is_file():
        df = io.read_table(tentative, MATCHES)
        src = "tentative"
    else:
        df = io.read_table(verified, MATCHES)
        src = "verified" if status == "ok" else f"verified (status {status}, no tentative matches)"
    return df[["xa", "ya"]].to_numpy(float), df[["xb", "yb"]].to_numpy(float), src


def main_two_view(conf: dict | None, verified: str | Path, verified_json: str | Path | None,
                  tentative: str | Path | None, camera_a: str | Path, camera_b: str | Path, output: str | Path,
                  background_a: str | Path | None = None, background_b: str | Path | None = None,
                  undistorted_a: str | Path | None = None, undistorted_b: str | Path | None = None,
                  calib_single_a: str | Path | None = None, calib_single_b: str | Path | None = None) -> Path:
    """Two-view calibration of a pair from its matches (distorted pixels). With the cameras'
    calib_single.json given (status ok), their focal lengths anchor the pair when the
    two-focal solution from F is unstable (see calibrate_two_view)."""
    ia, ib = io.read_json(camera_a), io.read_json(camera_b)
    size_a = (int(ia["width"]), int(ia["height"]))
    size_b = (int(ib["width"]), int(ib["height"]))
    xa, xb, source = load_matches(verified, verified_json, tentative)
    tv_conf = two_view_conf(conf)
    note = f"matches: {source} ({len(xa)})"
    if source == "tentative":
        keep = prefilter(xa, xb, size_a, size_b, seed=tv_conf.seed)
        note += f", verification failed: own prefilter kept {int(keep.sum())}, then own LO-RANSAC"
        xa, xb = xa[keep], xb[keep]
    anchors = [_single_focal(p) for p in (calib_single_a, calib_single_b)]
    lams = [_single_lam(p) for p in (calib_single_a, calib_single_b)]
    lines = [_single_lam(p, require_ok=False) for p in (calib_single_a, calib_single_b)]
    rec = calibrate_two_view(xa, xb, size_a, size_b, tv_conf, f_known_a=anchors[0], f_known_b=anchors[1],
                             lam_single_a=lams[0], lam_single_b=lams[1], lam_lines_a=lines[0], lam_lines_b=lines[1])
    rec["matches_source"] = source
    rec["reason"] = f"{rec['reason']} [{note}]"
    rec["camera_a"], rec["camera_b"] = ia.get("camera"), ib.get("camera")
    io.write_json(rec, output)
    for bg, out, lam, tag in ((background_a, undistorted_a, rec.get("lam_a"), "a"), (background_b, undistorted_b, rec.get("lam_b"), "b")):
        if bg and out:
            img = io.read_image(bg)
            lam = lam if lam is not None and np.isfinite(lam) else 0.0
            io.write_image(label_image(undistort_image(img, lam), f"two-view ({tag}): {rec['status']}"), out)
    return Path(output)


def _single_focal(path: str | Path | None) -> tuple[float, float] | None:
    """(f, 1-sigma) of a calib_single.json with status ok, else None."""
    if not path:
        return None
    rec = io.read_json(path)
    f, sd = rec.get("f"), rec.get("f_std")
    if rec.get("status") != "ok" or f is None or not np.isfinite(f) or f <= 0:
        return None
    return float(f), float(sd) if sd is not None and np.isfinite(sd) else 0.05 * float(f)


def _single_lam(path: str | Path | None, require_ok: bool = True) -> float | None:
    """Division parameter `lam` (scaled coordinates) of a calib_single.json with status ok, else
    None; with require_ok=False, of any calib_single.json whose distortion rests on at least
    `min_arcs` straight arcs (the focal may have failed: e.g. no Manhattan structure)."""
    if not path:
        return None
    rec = io.read_json(path)
    lam = rec.get("lam")
    if lam is None or not np.isfinite(lam):
        return None
    if require_ok:
        return float(lam) if rec.get("status") == "ok" else None
    min_arcs = (rec.get("conf") or {}).get("min_arcs", SingleViewConf().min_arcs)
    return float(lam) if int(rec.get("n_arcs_straight", 0)) >= min_arcs else None


__all__ = ["main_single", "main_two_view", "load_matches", "prefilter", "single_conf", "two_view_conf", "centre_scale"]
