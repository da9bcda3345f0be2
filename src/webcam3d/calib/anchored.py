"""Two-view focal lengths anchored by one known focal (e.g. a reliable single-view one): the
other focal from F given it, refined on the matches with the known focal held (scaled
coordinates, see webcam3d.calib.coords)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from webcam3d.calib.focal import anchored_pp_sensitivity, focal_given_other, focal_given_other_slope, propagated_std
from webcam3d.calib.options import TwoViewConf
from webcam3d.calib.refine import rank2_F, rank2_params, robust_covariance
from webcam3d.calib.solver import sampson_distorted
from webcam3d.geometry import skew

Array = np.ndarray


def refine_known_focal(F: Array, lam_a: float, lam_b: float, f_known: float, f_other0: float, known: str,
                       qa: Array, qb: Array, sa: float, sb: float, thr: float, lam_bounds: tuple[float, float],
                       lam_known: float | None = None) -> dict:
    """Robust refinement with one focal fixed (scaled units): F = K_b^-T [t]x R K_a^-1 with
    R, unit t, the other focal and both lam free (8 parameters), distorted Sampson error.
    lam_known: hold the known camera's distortion at this value too (its single-view estimate,
    from lines over the whole image; the matches may cover only part of it).
    Returns dict(f_other, lam_a, lam_b, F, x, jac, resid, rms)."""
    fa0, fb0 = (f_known, f_other0) if known == "a" else (f_other0, f_known)
    E = np.diag([fb0, fb0, 1.0]) @ F @ np.diag([fa0, fa0, 1.0])
    U, V, _ = rank2_params(E)
    W = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    R0, t0 = U @ W @ V.T, U[:, 2]
    B = np.linalg.svd(t0[None])[2][1:].T  # tangent basis of the unit sphere at t0 [3 x 2]
    lo, hi = lam_bounds

    def model(x):
        R = R0 @ Rotation.from_rotvec(x[:3]).as_matrix()
        t = t0 + B @ x[3:5]
        t = t / np.linalg.norm(t)
        fo = np.exp(x[5])
        fa, fb = (f_known, fo) if known == "a" else (fo, f_known)
        Fm = np.diag([1 / fb, 1 / fb, 1.0]) @ skew(t) @ R @ np.diag([1 / fa, 1 / fa, 1.0])
        return Fm / np.linalg.norm(Fm)

    held = lam_known is not None and np.isfinite(lam_known)
    ik = 6 if known == "a" else 7  # index of the known camera's lam in x

    def full(x):
        return np.insert(x, ik, lam_known) if held else x

    def fun(x):
        x = full(x)
        return sampson_distorted(model(x), x[6], x[7], qa, qb, sa, sb)

    x0 = np.array([0, 0, 0, 0, 0, np.log(f_other0), np.clip(lam_a, lo, hi), np.clip(lam_b, lo, hi)], float)
    bounds = ([-np.inf] * 5 + [np.log(0.05), lo, lo], [np.inf] * 5 + [np.log(50.0), hi, hi])
    if held:
        x0 = np.delete(x0, ik)
        bounds = (bounds[0][:ik] + bounds[0][ik + 1:], bounds[1][:ik] + bounds[1][ik + 1:])
    res = least_squares(fun, x0, loss="soft_l1", f_scale=thr, method="trf", x_scale="jac", max_nfev=200, bounds=bounds)
    res.x = full(res.x)
    r = res.fun
    cov = robust_covariance(res.jac, r)
    return {"f_other": float(np.exp(res.x[5])), "f_other_std": float(np.exp(res.x[5]) * np.sqrt(max(cov[5, 5], 0))),
            "lam_a": float(res.x[6]), "lam_b": float(res.x[7]), "F": model(res.x), "resid": r,
            "rms": float(np.sqrt(np.mean(r**2)))}


def anchored_focals(ref: dict, F: Array, sa: float, sb: float, f_known_a, f_known_b, conf: TwoViewConf,
                    data: tuple | None = None, lam_known: tuple[float | None, float | None] = (None, None)) -> dict:
    """The other focal from F given one known focal (pixels, with 1-sigma): the known one
    with the smaller relative uncertainty anchors. ref: the pair's refinement (`refine`);
    data: (qa, qb, threshold_px, lam_bounds) of the inliers to refine on, or None for F alone;
    lam_known: per camera a distortion to hold when that camera anchors.
    Returns a dict with ok, f_a, f_b (px), their 1-sigma, rel_std, residual, source, reason."""
    cands = [(fk[1] / fk[0], side, fk) for side, fk in (("a", f_known_a), ("b", f_known_b))
             if fk is not None and np.isfinite(fk[0]) and fk[0] > 0]
    if not cands:
        return {"ok": False, "reason": "no usable known focal"}
    _, side, (fk, fk_std) = min(cands)
    s_known = sa if side == "a" else sb
    f_o, resid = focal_given_other(F, fk / s_known, side)
    if data is not None and np.isfinite(f_o):
        return _refined(ref, F, sa, sb, side, (fk, fk_std), f_o, resid, conf, data, lam_known[0 if side == "a" else 1])
    return _from_F(ref, F, sa, sb, side, (fk, fk_std), f_o, resid, conf)


def _refined(ref: dict, F: Array, sa: float, sb: float, side: str, known: tuple[float, float], f_o: float, resid: float,
             conf: TwoViewConf, data: tuple, lk: float | None) -> dict:
    """Anchored solution refined on the inliers with the known focal (and lk, if given) held."""
    fk, fk_std = known
    s_known, s_other = (sa, sb) if side == "a" else (sb, sa)
    other = "b" if side == "a" else "a"
    qa, qb, thr, lam_bounds = data
    kr = refine_known_focal(F, ref["lam_a"], ref["lam_b"], fk / s_known, f_o, side, qa, qb, sa, sb, thr, lam_bounds, lk)
    f_k = kr["f_other"]
    slope = focal_given_other_slope(F, fk / s_known, side, 1e-4 * (fk / s_known))
    std_o = float(np.hypot(kr["f_other_std"], slope * (fk_std if np.isfinite(fk_std) else 0.0) / s_known)) * s_other
    rel = std_o / (f_k * s_other)
    resid_k = kr["rms"]
    out = {"known": side, "f_known": fk, "f_known_std": fk_std, "refined": True, "rms_sampson_px": resid_k,
           "residual": resid, "rel_std": max(rel, fk_std / fk if np.isfinite(fk_std) else 0.0),
           f"f_{side}": fk, f"f_{other}": f_k * s_other, f"f_{side}_std": fk_std, f"f_{other}_std": std_o,
           "lam_a": kr["lam_a"], "lam_b": kr["lam_b"],
           "lam_known_held": lk is not None and bool(np.isfinite(lk)),
           "source": f"f_{side} from single view, f_{other} from the pair refined with f_{side} fixed"
                     + (f" (and camera {side}'s single-view distortion)" if lk is not None and np.isfinite(lk) else "")}
    problems = []
    sens = anchored_pp_sensitivity(kr["F"], fk / s_known, side, conf.pp_radius_frac * 2.0, conf.pp_radius_frac * 2.0)
    out["focal_pp_sensitivity"] = sens
    if sens > conf.max_pp_sensitivity:
        problems.append(f"anchored focal depends on the unknown principal points ({'more than 100' if not np.isfinite(sens) else f'{100 * sens:.0f}'} % "
                        f"for {100 * conf.pp_radius_frac:.0f} % of the image size)")
    if resid_k > 1.5 * float(np.sqrt(np.mean(ref["resid"] ** 2))) + 0.1:
        problems.append(f"fixed focal does not fit the matches (rms {resid_k:.2f} px)")
    if rel > conf.max_rel_focal_std:
        problems.append(f"focal given f_{side} unstable (relative 1-sigma {rel:.2f})")
    out["ok"] = not problems
    out["reason"] = "; ".join(problems) or "ok"
    out["F_scaled"] = kr["F"]
    return out


def _from_F(ref: dict, F: Array, sa: float, sb: float, side: str, known: tuple[float, float], f_o: float, resid: float,
            conf: TwoViewConf) -> dict:
    """Anchored solution from F alone (the singular-value condition), 1-sigma propagated from
    the pair's refinement and the known focal's 1-sigma."""
    fk, fk_std = known
    s_known, s_other = (sa, sb) if side == "a" else (sb, sa)
    other = "b" if side == "a" else "a"

    def focals(x):
        return [focal_given_other(rank2_F(ref["U0"], ref["V0"], x), fk / s_known, side)[0]]

    std_F, _ = propagated_std(ref, focals)
    df = focal_given_other_slope(F, fk / s_known, side, 1e-4 * fk / s_known)
    std_o = float(np.hypot(std_F[0], df * (fk_std if np.isfinite(fk_std) else 0.0) / s_known)) * s_other
    f_o *= s_other
    rel = std_o / f_o if np.isfinite(f_o) else np.inf
    out = {"known": side, "f_known": fk, "f_known_std": fk_std, f"f_{other}_from_F": f_o, "residual": resid,
           "rel_std": max(rel, fk_std / fk if np.isfinite(fk_std) else 0.0),
           f"f_{side}": fk, f"f_{other}": f_o, f"f_{side}_std": fk_std, f"f_{other}_std": std_o,
           "source": f"f_{side} from single view, f_{other} from F given f_{side}"}
    problems = []
    if not np.isfinite(f_o):
        problems.append("no solution")
    if resid > conf.max_anchor_residual:
        problems.append(f"E not essential with the known focal (singular-value gap {resid:.2f})")
    if rel > conf.max_rel_focal_std:
        problems.append(f"focal from F given f_{side} unstable (relative 1-sigma {rel:.2f})")
    out["ok"] = not problems
    out["reason"] = "; ".join(problems) or "ok"
    return out
