"""The single-view calibration figure: the image with its arcs coloured by the vanishing point
they converge to, beside the image undistorted with the estimated distortion."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.calib.arc_distortion import arc_lines, pack
from webcam3d.calib.coords import centre_scale
from webcam3d.calib.options import SingleViewConf
from webcam3d.calib.single_view import undistort_image
from webcam3d.calib.vanishing import vp_consistency
from webcam3d.geometry import undistort_normalized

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
    lines, rms = arc_lines(A, lam)
    straight = rms < conf.line_rms_px / s
    labels[straight] = -1
    vps = rec.get("vps") or []
    if not vps or not straight.any():
        return labels
    u = undistort_normalized(A.q, lam)
    cnt = np.bincount(A.idx, minlength=A.n)
    mids = np.column_stack([np.bincount(A.idx, u[:, 0], A.n), np.bincount(A.idx, u[:, 1], A.n)]) / cnt[:, None]
    ang = vp_consistency(np.array([v["v"] for v in vps]), lines, mids)  # [n_vps x n_arcs]
    best = np.argmin(ang, axis=0)
    hit = straight & (ang[best, np.arange(len(arcs))] < conf.vp_angle_deg)
    labels[hit] = best[hit]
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
    thick = max(1, round(max(img.shape[:2]) / 640))
    for a, lab in zip(arcs, labels):
        col = CURVED_COLOUR if lab == -2 else STRAIGHT_COLOUR if lab == -1 else colour.get(int(lab), OTHER_COLOUR)
        p = np.round(np.asarray(a) - 0.5).astype(int)
        ok = (p[:, 0] >= 0) & (p[:, 0] < img.shape[1]) & (p[:, 1] >= 0) & (p[:, 1] < img.shape[0])
        mask = np.zeros(img.shape[:2], np.uint8)
        mask[p[ok, 1], p[ok, 0]] = 1
        if thick > 1:
            mask = cv2.dilate(mask, np.ones((thick, thick), np.uint8))
        left[mask > 0] = col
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
