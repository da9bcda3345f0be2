"""Is F determined by its inliers? One homography explaining them (planar or distant scene,
pure rotation, identical views), and the parallax inliers that only some resampled F's
accept."""

from __future__ import annotations

import numpy as np

from webcam3d.geometry import transfer_error
from webcam3d.verification.estimation import VerifyConf, homography_support

Array = np.ndarray


def degeneracy(xa: Array, xb: Array, inliers: Array, conf: VerifyConf) -> dict:
    """Is F determined by its inliers? Fits one homography to the inliers (at twice the F
    threshold, to allow for F's one-sided Sampson error) and reports `homography_fraction`
    (inliers it explains / F inliers), `H`, `zero_parallax` (H is the identity within the
    threshold: identical views) and `f_status` "degenerate" / "ok" with `f_reason`."""
    r = conf.reliability
    k = int(inliers.sum())
    if k < 8:
        return {"f_status": "none", "f_reason": f"only {k} inliers: F undetermined", "H": None,
                "homography_fraction": None, "zero_parallax": False}
    ya, yb = xa[inliers], xb[inliers]
    H, hm = homography_support(ya, yb, 2.0 * conf.threshold_px, conf.seed)
    frac = float(hm.mean()) if H is not None else 0.0
    zero = bool(np.median(np.linalg.norm(yb - ya, axis=1)) < conf.threshold_px
                and np.mean(np.linalg.norm(yb - ya, axis=1) < 2.0 * conf.threshold_px) >= r.max_homography_fraction)
    out = {"H": H, "homography_fraction": frac, "zero_parallax": zero, "f_status": "ok", "f_reason": ""}
    if zero:
        out |= {"f_status": "degenerate", "f_reason": "zero parallax: the matched points do not move between the "
                "images (identical views), F undetermined"}
    elif frac >= r.max_homography_fraction:
        out |= {"f_status": "degenerate", "f_reason": f"homography explains {frac * 100:.0f} % of the {k} inliers "
                "(planar or distant scene, or pure rotation): F degenerate"}
    return out


def contested_parallax(xa: Array, xb: Array, inliers: Array, frequency: Array, H: Array | None,
                       conf: VerifyConf) -> dict:
    """Parallax inliers (inliers farther than 2 threshold_px from the homography H [3 x 3],
    x_b ~ H x_a, in image b; all inliers when H is None) and how many of them are contested:
    accepted by fewer than `stable_frequency` of the resampled F's (`frequency` [N] from
    bootstrap_stability). Returns n_parallax, n_contested, contested_share (None without
    parallax inliers) and mask [N] (the contested parallax inliers)."""
    r = conf.reliability
    idx = np.flatnonzero(inliers)
    par = np.ones(len(idx), bool)
    if H is not None and len(idx):
        par = ~(np.linalg.norm(transfer_error(H, xa[idx], xb[idx]), axis=1) < 2.0 * conf.threshold_px)
    n_par = int(par.sum())
    contested = idx[par][frequency[idx[par]] < r.stable_frequency]
    mask = np.zeros(len(inliers), bool)
    mask[contested] = True
    return {"n_parallax": n_par, "n_contested": len(contested), "contested_share": len(contested) / n_par if n_par else None,
            "mask": mask}
