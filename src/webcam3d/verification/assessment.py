"""The reliability checks of an estimated F and their verdict: the a-contrario count, the
coverage of both images, the stability under resampling, the confirmed inliers and the
confidence (see webcam3d.verification)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError
from scipy.special import gammaln

from webcam3d.geometry import sampson_distance
from webcam3d.verification.degeneracy import contested_parallax, degeneracy
from webcam3d.verification.estimation import ReliabilityConf, VerifyConf, estimate_fundamental

Array = np.ndarray


def log10_nfa(n: int, k: int, threshold_px: float, size: tuple[int, int]) -> float:
    """A-contrario log10 number of false alarms for k of n matches agreeing with an F
    (7-point minimal sample) at threshold_px in an image of size (width, height)."""
    if k <= 7 or n <= 7:
        return float("inf")
    w, h = size
    p = min(1.0, 2.0 * threshold_px * np.hypot(w, h) / (w * h))
    lc = lambda a, b: (gammaln(a + 1) - gammaln(b + 1) - gammaln(a - b + 1)) / np.log(10)  # noqa: E731
    return float(np.log10(n - 7) + lc(n, k) + lc(k, 7) + (k - 7) * np.log10(p))


def coverage(x: Array, size: tuple[int, int], grid: int = 8, trim: float = 0.1) -> tuple[float, int]:
    """Robust spread of points x [N x 2] in an image of size (width, height): (area of the
    convex hull of the points left after dropping the `trim` fraction farthest from their
    median, as a fraction of the image area; number of cells of a grid x grid partition
    holding at least 2 points). Both ignore a few stray inliers around a tight cluster."""
    w, h = size
    if len(x) == 0:
        return 0.0, 0
    ij = np.floor(np.clip(x / [w, h], 0, 1 - 1e-9) * grid).astype(int)
    _, counts = np.unique(ij, axis=0, return_counts=True)
    cells = int(np.sum(counts >= 2))
    d = np.linalg.norm(x - np.median(x, axis=0), axis=1)
    keep = x[d <= np.quantile(d, 1.0 - trim)] if len(x) >= 10 else x
    if len(keep) < 3:
        return 0.0, cells
    try:
        area = ConvexHull(keep).volume  # 2D: volume is the area
    except QhullError:  # collinear
        area = 0.0
    return float(min(1.0, area / (w * h))), cells


def epipoles(F: Array) -> tuple[Array, Array]:
    """Unit homogeneous epipoles (e_a, e_b) of F: F e_a = 0 (in image a), F^T e_b = 0."""
    _, _, vt = np.linalg.svd(F)
    _, _, ut = np.linalg.svd(F.T)
    return vt[-1], ut[-1]


def epipole_angle_deg(e1: Array, e2: Array, size: tuple[int, int]) -> float:
    """Angle (deg) between the viewing directions of two homogeneous epipoles [3] of an image
    of size (width, height) through a nominal camera (focal = diagonal, centred principal
    point); sign-invariant, finite for epipoles at infinity."""
    w, h = size
    Kinv = np.linalg.inv(np.array([[np.hypot(w, h), 0, w / 2], [0, np.hypot(w, h), h / 2], [0, 0, 1.0]]))
    d1, d2 = Kinv @ e1, Kinv @ e2
    c = abs(float(d1 @ d2)) / (np.linalg.norm(d1) * np.linalg.norm(d2))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def bootstrap_stability(xa: Array, xb: Array, inliers: Array, conf: VerifyConf, F: Array | None = None,
                        size_a: tuple[int, int] | None = None, size_b: tuple[int, int] | None = None) -> dict:
    """Re-estimate F on `n_bootstrap` random subsets of the tentatives. Returns a dict with
    `stability` (mean Jaccard index between the inlier set and each subset F's inlier set over
    all tentatives), `bootstrap_jaccard` [B], `frequency` [N] (share of the subset F's whose
    inliers, at threshold_px over all tentatives, include each tentative), and when F and the sizes are given
    `bootstrap_sampson_px` (median over subsets of the median Sampson distance (px) of the full
    inlier set to the subset's F) and `bootstrap_epipole_deg` (median over subsets of the larger
    of the two epipole direction changes, see epipole_angle_deg)."""
    r = conf.reliability
    rng = np.random.default_rng(conf.seed)
    n = len(xa)
    m = max(8, int(round(r.bootstrap_fraction * n)))
    jac, samp, epi = [], [], []
    hits = np.zeros(n)
    e_full = epipoles(F) if F is not None else None
    for b in range(r.n_bootstrap):
        sub = rng.choice(n, size=min(n, m), replace=False)
        Fb, _ = estimate_fundamental(xa[sub], xb[sub], VerifyConf(
            estimator=conf.estimator, threshold_px=conf.threshold_px, confidence=conf.confidence,
            max_iters=conf.max_iters, seed=conf.seed + 1 + b))
        if Fb is None:
            jac.append(0.0)
            samp.append(np.inf)
            epi.append(90.0)
            continue
        db = sampson_distance(Fb, xa, xb)
        ib = db < conf.threshold_px
        hits += ib
        union = np.sum(ib | inliers)
        jac.append(float(np.sum(ib & inliers) / union) if union else 0.0)
        samp.append(float(np.median(db[inliers])) if inliers.any() else np.inf)
        if e_full is not None and size_a is not None and size_b is not None:
            ea, eb = epipoles(Fb)
            epi.append(max(epipole_angle_deg(ea, e_full[0], size_a), epipole_angle_deg(eb, e_full[1], size_b)))
    out = {"stability": float(np.mean(jac)) if jac else 0.0, "bootstrap_jaccard": jac,
           "frequency": hits / r.n_bootstrap if r.n_bootstrap else np.ones(n)}  # no resampling: all confirmed
    if F is not None:
        out["bootstrap_sampson_px"] = float(np.median(samp)) if samp else None
        out["bootstrap_epipole_deg"] = float(np.median(epi)) if epi else None
    return out


def _confirm(xa: Array, xb: Array, inliers: Array, freq: Array, conf: VerifyConf) -> tuple[Array, dict, dict, bool]:
    """The confirmed inliers: those at least `min_confirm_frequency` of the resampled F's
    (frequency freq [N]) accept, less the contested parallax inliers when they make F
    ambiguous. Returns (confirmed mask [N], degeneracy of the inliers confirmed by frequency,
    contested-parallax record with n_contested_dropped, whether F is ambiguous)."""
    r = conf.reliability
    k_est = int(inliers.sum())
    confirmed = inliers & (freq >= r.min_confirm_frequency) if k_est >= 8 else inliers.copy()
    # parallax inliers (off the dominant homography of the confirmed inliers) that only some
    # resampled F's accept; when they are a large share, F is ambiguous and they are not verified
    deg0 = degeneracy(xa, xb, confirmed, conf)
    con = contested_parallax(xa, xb, confirmed, freq, deg0["H"], conf)
    ambiguous = (con["n_parallax"] >= r.min_parallax_inliers and con["contested_share"] is not None
                 and con["contested_share"] >= r.max_contested_parallax)
    contested = con.pop("mask")
    if ambiguous:  # the contested parallax matches are not verified
        confirmed &= ~contested
    # a degenerate F (one homography explains the inliers) has a poorly determined parallax part
    # by definition: its matches rest on the homography, so ambiguity only drops the contested ones
    ambiguous_f = ambiguous and deg0["f_status"] == "ok"
    con["n_contested_dropped"] = int(contested.sum()) if ambiguous else 0
    return confirmed, deg0, con, ambiguous_f


def _checks(xa: Array, xb: Array, F: Array, inliers: Array, confirmed: Array, size_a: tuple[int, int],
            size_b: tuple[int, int], boot: dict, con: dict, conf: VerifyConf) -> dict:
    """The checks record: counts, log10 NFA and coverage of the confirmed inliers, the
    resampling record `boot`, the contested parallax `con` and the inliers' median Sampson."""
    n, k_est, k = len(xa), int(inliers.sum()), int(confirmed.sum())
    nfa = max(log10_nfa(n, k, conf.threshold_px, size_a), log10_nfa(n, k, conf.threshold_px, size_b))
    hull_a, cells_a = coverage(xa[confirmed], size_a, conf.reliability.grid)
    hull_b, cells_b = coverage(xb[confirmed], size_b, conf.reliability.grid)
    res = sampson_distance(F, xa[confirmed], xb[confirmed]) if k else np.zeros(0)
    return {
        "n_tentative": n, "n_inliers": k, "n_inliers_estimator": k_est, "inlier_ratio": k / n if n else 0.0,
        "log10_nfa": nfa,
        "hull_fraction_a": hull_a, "hull_fraction_b": hull_b, "grid_cells_a": cells_a, "grid_cells_b": cells_b,
        **boot, **con,
        "median_sampson_px": float(np.median(res)) if k else None,
    }


def _problems(c: dict, bs: float | None, r: ReliabilityConf) -> list[str]:
    """Why the checks record c does not support the pair: count, chance, support, coverage and
    resampling checks (bs: the inliers' median Sampson to the resampled F's)."""
    n, k, k_est, nfa, stab = c["n_tentative"], c["n_inliers"], c["n_inliers_estimator"], c["log10_nfa"], c["stability"]
    hull_a, hull_b, cells_a, cells_b = c["hull_fraction_a"], c["hull_fraction_b"], c["grid_cells_a"], c["grid_cells_b"]
    problems = []
    if k < r.min_inliers:
        problems.append(f"only {k} inliers (< {r.min_inliers})")
    if not nfa <= r.max_log10_nfa:
        problems.append(f"{k} inliers of {n} tentatives could be chance (log10 NFA {nfa:.1f} > {r.max_log10_nfa})")
    if n and k / n < r.min_inlier_ratio and k < r.min_inliers_any_ratio:
        problems.append(f"{k} inliers are only {k / n * 100:.0f} % of {n} tentatives (< {r.min_inlier_ratio * 100:.0f} % "
                        f"with fewer than {r.min_inliers_any_ratio} inliers)")
    if min(hull_a, hull_b) < r.min_hull_fraction or min(cells_a, cells_b) < r.min_grid_cells:
        problems.append(f"inliers clustered (hull {hull_a:.3f}/{hull_b:.3f} of the images, "
                        f"{cells_a}/{cells_b} of {r.grid * r.grid} grid cells)")
    if stab < r.min_stability:
        problems.append(f"unstable under resampling (mean Jaccard {stab:.2f} < {r.min_stability})")
    if k_est >= 8 and (bs is None or not bs <= r.max_bootstrap_sampson_px):
        problems.append(f"F unstable under resampling (inliers' median Sampson {bs:.1f} px to resampled F > "
                        f"{r.max_bootstrap_sampson_px} px)")
    return problems


def _flag_unstable_f(deg: dict, k: int, be: float | None, problems: list[str], r: ReliabilityConf) -> None:
    """Mark F "unstable" in deg when its epipoles move by more than max_bootstrap_epipole_deg
    (be) under resampling; with fewer than min_inliers_unstable_f inliers, also a problem."""
    if k >= 8 and deg["f_status"] == "ok" and (be is None or not be <= r.max_bootstrap_epipole_deg):
        # F poorly determined (narrow view, nearly planar or distant scene): a flag on F, not on
        # the matches, which stay verified
        deg |= {"f_status": "unstable", "f_reason": f"epipoles move {be:.0f} deg under resampling "
                f"(> {r.max_bootstrap_epipole_deg:.0f} deg): F poorly determined"}
        if k < r.min_inliers_unstable_f:  # few inliers and no stable geometry: not supported
            problems.append(f"epipoles unstable under resampling ({be:.0f} deg) with only {k} inliers "
                            f"(< {r.min_inliers_unstable_f})")


def _confidence(c: dict, r: ReliabilityConf) -> float:
    """Product of soft scores of the count, coverage and stability checks, each 1 when
    comfortably passed."""
    nfa = c["log10_nfa"]
    c_count = 1.0 / (1.0 + 10.0 ** ((nfa - r.max_log10_nfa) / 4.0)) if np.isfinite(nfa) else 0.0
    c_cov = (min(1.0, min(c["hull_fraction_a"], c["hull_fraction_b"]) / max(2 * r.min_hull_fraction, 1e-12))
             * min(1.0, min(c["grid_cells_a"], c["grid_cells_b"]) / max(2 * r.min_grid_cells, 1e-12)))
    return float(np.clip(c_count * c_cov * c["stability"], 0.0, 1.0))


def assess(xa: Array, xb: Array, F: Array, inliers: Array, size_a: tuple[int, int], size_b: tuple[int, int],
           conf: VerifyConf) -> tuple[str, str, float, dict, Array]:
    """Reliability of an estimated F: (status, reason, confidence, checks, confirmed inlier
    mask [N]: the inliers that at least `min_confirm_frequency` of the resampled F's accept,
    less the contested parallax inliers when F is ambiguous, see webcam3d.verification).
    The count, coverage and degeneracy checks are on the confirmed inliers; the resampling
    checks compare the estimator's inlier set with the resampled F's."""
    r = conf.reliability
    n, k_est = len(xa), int(inliers.sum())
    boot = bootstrap_stability(xa, xb, inliers, conf, F, size_a, size_b) if k_est >= 8 else \
        {"stability": 0.0, "bootstrap_jaccard": [], "bootstrap_sampson_px": None, "bootstrap_epipole_deg": None,
         "frequency": np.zeros(n)}
    freq = boot.pop("frequency")
    confirmed, deg0, con, ambiguous_f = _confirm(xa, xb, inliers, freq, conf)
    checks = _checks(xa, xb, F, inliers, confirmed, size_a, size_b, boot, con, conf)
    k = checks["n_inliers"]
    bs, be = boot.get("bootstrap_sampson_px"), boot.get("bootstrap_epipole_deg")
    problems = _problems(checks, bs, r)
    if ambiguous_f:
        problems.append(f"F ambiguous: {con['n_contested']} of the {con['n_parallax']} inliers off the dominant "
                        f"homography are accepted by fewer than {r.stable_frequency * 100:.0f} % of the resampled F's "
                        f"({con['contested_share'] * 100:.0f} % >= {r.max_contested_parallax * 100:.0f} %; dropped)")
    deg = degeneracy(xa, xb, confirmed, conf) if con["n_contested_dropped"] else deg0
    _flag_unstable_f(deg, k, be, problems, r)
    checks |= {key: deg[key] for key in ("f_status", "homography_fraction", "zero_parallax")}
    confidence = _confidence(checks, r)
    checks["degeneracy"] = deg
    note = f"; {deg['f_reason']}" if deg["f_status"] != "ok" else ""
    if problems:
        return "unreliable", "; ".join(problems) + note, confidence, checks, confirmed
    return "ok", (f"{k} inliers ({k_est - k} of the estimator's unconfirmed), log10 NFA {checks['log10_nfa']:.0f}, hull "
                  f"{min(checks['hull_fraction_a'], checks['hull_fraction_b']):.2f}, stability {checks['stability']:.2f}, "
                  f"resampled F {bs:.2f} px / {be:.1f} deg, "
                  f"{con['n_contested']}/{con['n_parallax']} parallax inliers contested"
                  f"{' (dropped)' if con['n_contested_dropped'] else ''}{note}"), confidence, checks, confirmed
