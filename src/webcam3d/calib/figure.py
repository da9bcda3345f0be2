"""The single-view calibration figure: the image with its arcs coloured by the vanishing point
they converge to, beside the image undistorted with the estimated distortion."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.calib.arc_distortion import arc_lines, pack
from webcam3d.calib.coords import centre_scale
from webcam3d.calib.options import SingleViewConf
from webcam3d.calib.single_view import undistort_image
from webcam3d.calib.vanishing import line_segments, vp_consistency

Array = np.ndarray

# BGR: the chosen orthogonal pair and third direction, then the other vanishing points
MANHATTAN_COLOURS = [(60, 60, 255), (60, 220, 60), (255, 120, 40)]
OTHER_COLOUR = (0, 220, 255)
STRAIGHT_COLOUR = (255, 255, 255)  # straight under the distortion, no vanishing point
CURVED_COLOUR = (110, 110, 110)  # not straight under the distortion


def arc_labels(arcs: list[Array], rec: dict, conf: SingleViewConf = SingleViewConf()) -> Array:
    """Per arc: index of the vanishing point in rec["vps"] it converges to (within
    conf.vp_angle_deg after undistortion with rec["lam"]), -1 straight without one, -2 not straight."""
    labels = np.full(len(arcs), -2)
    lam = rec.get("lam")
    if not arcs or lam is None or not np.isfinite(lam):
        return labels
    c, s = centre_scale(rec["width"], rec["height"])
    arcs_q = [(np.asarray(a, float) - c) / s for a in arcs]
    A = pack(arcs_q, np.array([len(a) for a in arcs_q], float))
    _, rms = arc_lines(A, lam)
    straight = rms < conf.line_rms_px / s
    labels[straight] = -1
    vps = rec.get("vps") or []
    if not vps or not straight.any():
        return labels
    lines, mids, _ = line_segments(A, lam, straight)
    ang = vp_consistency(np.array([v["v"] for v in vps]), lines, mids)  # [n_vps x n_straight]
    best = np.argmin(ang, axis=0)
    hit = ang[best, np.arange(len(best))] < conf.vp_angle_deg
    labels[np.flatnonzero(straight)[hit]] = best[hit]
    return labels


def single_view_figure(image: Array, arcs: list[Array], rec: dict, conf: SingleViewConf = SingleViewConf()) -> Array:
    """[H x 2W x 3] BGR: left the image with its arcs coloured by vanishing point (the chosen
    orthogonal directions red, green, blue; other vanishing points yellow; straight without one
    white; not straight grey), right the image undistorted with rec["lam"] (black without a
    preimage); both labelled with the status and focal."""
    img = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    left = (0.6 * img).astype(np.uint8)
    labels = arc_labels(arcs, rec, conf)
    m = rec.get("manhattan") or {}
    order = [i for i in (*(m.get("pair") or ()), m.get("third")) if i is not None]
    colour = {i: MANHATTAN_COLOURS[j] for j, i in enumerate(order)}
    cols = np.array([CURVED_COLOUR if lab == -2 else STRAIGHT_COLOUR if lab == -1 else colour.get(int(lab), OTHER_COLOUR)
                     for lab in labels], np.uint8).reshape(-1, 3)
    # index of the last arc drawn at each pixel (a later arc covers an earlier one), widened by a max filter
    last = np.full(img.shape[:2], -1.0, np.float32)
    for i, a in enumerate(arcs):
        p = np.round(np.asarray(a) - 0.5).astype(int)
        ok = (p[:, 0] >= 0) & (p[:, 0] < img.shape[1]) & (p[:, 1] >= 0) & (p[:, 1] < img.shape[0])
        last[p[ok, 1], p[ok, 0]] = i
    thick = max(1, round(max(img.shape[:2]) / 640))
    if thick > 1:
        last = cv2.dilate(last, np.ones((thick, thick), np.uint8))
    drawn = last >= 0
    left[drawn] = cols[last[drawn].astype(int)]
    lam = rec.get("lam")
    lam = float(lam) if lam is not None and np.isfinite(lam) else 0.0
    right = undistort_image(img, lam)
    f = rec.get("f")
    head = f"single view: {rec.get('status', '?')}" + (f", f = {f:.0f} px" if f is not None and np.isfinite(f) else "")
    return np.hstack([label_image(left, f"{head}; {len(arcs)} arcs by vanishing point"), label_image(right, f"undistorted, lam = {lam:.3f}")])


def label_image(img: Array, text: str) -> Array:
    """A copy of img [H x W x 3] (or grey) with text in its top-left corner."""
    out = img.copy() if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    scale = max(out.shape[1] / 1600, 0.5)
    cv2.putText(out, text, (10, int(30 * scale) + 5), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 255, 255), max(1, int(2 * scale)), cv2.LINE_AA)
    return out
