"""Ground-plane prior: the plane the moving objects travel on against the dominant planes of
the static structure.

Why: when two cameras' principal axes are nearly coplanar, the focal lengths are not
observable from the correspondences: a one-parameter family of metric reconstructions
(focal of one camera, and with it the other focal, the rotation and all structure) explains
every observation equally well (benchmarks/experiments/focal_family.py measures the family). Along that
family a projective distortion of 3D space changes angles between planes. Physically, objects
(people, cars, ships) move on the ground, which is horizontal, and the dominant static planes
of a built scene are either the ground itself or walls, which are vertical. So the plane
fitted to the trajectories should be parallel or perpendicular to each dominant static plane:
the angle between a facade and the trajectory plane leaves 90 degrees as the focal leaves the
true one, while the acceleration of the trajectories falls monotonically with the focal (a
minimum-acceleration prior has no minimum at the truth).

The relation (parallel or perpendicular) is chosen from the reconstruction itself: a static
plane within `max_dev_deg` of parallel (perpendicular) to the trajectory plane is taken as
parallel (perpendicular); planes in between carry no prior. Nothing here uses ground truth.

Frames: all points in the reconstruction's world frame (the gauge of webcam3d.recon.graph).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from webcam3d.recon.problem import State

Array = np.ndarray


def fit_plane(X: Array) -> tuple[Array, Array]:
    """Least-squares plane through X [N x 3] (N >= 3): (centroid [3], unit normal [3])."""
    X = np.asarray(X, float)
    if X.ndim != 2 or X.shape[1] != 3 or len(X) < 3:
        raise ValueError(f"fit_plane: need [N x 3] with N >= 3, got {X.shape}")
    c = X.mean(0)
    n = np.linalg.svd(X - c, full_matrices=False)[2][-1]
    return c, n


def ransac_plane(X: Array, thr: float, rng: np.random.Generator, iters: int = 300) -> Array:
    """Inlier mask [N] of the plane with the most points within thr of it (refined once by
    least squares on the inliers); all False if no plane was found."""
    X = np.asarray(X, float)
    best = np.zeros(len(X), bool)
    if len(X) < 3:
        return best
    for _ in range(iters):
        i = rng.choice(len(X), 3, replace=False)
        n = np.cross(X[i[1]] - X[i[0]], X[i[2]] - X[i[0]])
        nn = np.linalg.norm(n)
        if nn < 1e-12:
            continue
        inl = np.abs((X - X[i[0]]) @ (n / nn)) < thr
        if inl.sum() > best.sum():
            best = inl
    if best.sum() >= 3:
        c, n = fit_plane(X[best])
        best = np.abs((X - c) @ n) < thr
    return best


def trajectory_samples(state: State, dt: float) -> tuple[Array, list[tuple[int, Array]]]:
    """Positions [M x 3] of every spline every dt seconds, and the (spline id, times) they
    came from (to evaluate the same samples in another state)."""
    keys, X = [], []
    for s, sp in sorted(state.splines.items()):
        t = np.arange(sp.t0, sp.t_end + 1e-9, dt)
        if len(t):
            keys.append((s, t))
            X.append(sp.evaluate(t))
    return (np.concatenate(X) if X else np.zeros((0, 3))), keys


@dataclass
class PlaneRelation:
    """Members of the trajectory plane and of the static planes with a relation to it."""

    traj_keys: list[tuple[int, Array]]  # (spline id, times) sampled
    traj_inlier: Array  # [M] bool over those samples
    static_ids: list[Array] = field(default_factory=list)  # point ids per static plane
    kinds: list[str] = field(default_factory=list)  # "parallel" / "perpendicular" per static plane
    angles_deg: list[float] = field(default_factory=list)  # angle to the trajectory plane when found
    ref_normals: list[Array] = field(default_factory=list)  # [trajectory, static...] sign references
    skipped: list[dict] = field(default_factory=list)  # static planes without a relation

    def summary(self) -> dict:
        return {"trajectory_plane_samples": int(self.traj_inlier.sum()),
                "static_planes": [{"points": int(len(p)), "relation": k, "angle_deg": a}
                                  for p, k, a in zip(self.static_ids, self.kinds, self.angles_deg)],
                "static_planes_without_relation": self.skipped}


def angle_deg(n1: Array, n2: Array) -> float:
    """Angle (0..90 degrees) between two planes given by their normals."""
    return float(np.degrees(np.arccos(np.clip(abs(float(n1 @ n2)), 0.0, 1.0))))


def find_relation(state: State, scale: float, thr_rel: float = 0.005, min_traj_frac: float = 0.8,
                  min_static_frac: float = 0.15, min_static_points: int = 30, max_planes: int = 3,
                  max_dev_deg: float = 15.0, dt: float = 0.25, seed: int = 0,
                  min_aspect: float = 0.2) -> tuple[PlaneRelation | None, str]:
    """Fit the trajectory plane and up to max_planes dominant static planes (sequential RANSAC,
    threshold thr_rel * scale), and keep the static planes within max_dev_deg of parallel or
    perpendicular to the trajectory plane. Returns (relation, "") or (None, reason).

    Trajectories that are nearly collinear (the second singular value of their plane inliers
    below min_aspect times the first: objects on one straight street) do not define a plane:
    its normal may turn about the line at almost no cost, so no relation is formed."""
    rng = np.random.default_rng(seed)
    T, keys = trajectory_samples(state, dt)
    if len(T) < 20:
        return None, f"too few trajectory samples ({len(T)}) for a trajectory plane"
    thr = thr_rel * scale
    inl_t = ransac_plane(T, thr, rng)
    if inl_t.mean() < min_traj_frac:
        return None, (f"the trajectories do not lie on one plane ({inl_t.mean():.0%} of samples within "
                      f"{thr_rel:.1%} of the scene distance, need {min_traj_frac:.0%})")
    _, n_t = fit_plane(T[inl_t])
    sv = np.linalg.svd(T[inl_t] - T[inl_t].mean(0), compute_uv=False)
    if sv[1] < min_aspect * sv[0]:
        return None, (f"the trajectories are nearly collinear (spread across their line {sv[1] / sv[0]:.2f} of the "
                      f"spread along it, need {min_aspect:g}): no trajectory plane")
    ids = np.array(sorted(state.points), np.int64)
    if len(ids) < min_static_points:
        return None, f"too few static points ({len(ids)}) for a static plane"
    P = np.array([state.points[int(i)] for i in ids])
    rel = PlaneRelation(keys, inl_t, ref_normals=[n_t])
    left = np.ones(len(P), bool)
    for _ in range(max_planes):
        need = max(min_static_points, int(np.ceil(min_static_frac * len(P))))
        if left.sum() < need:
            break
        m = np.zeros(len(P), bool)
        m[np.flatnonzero(left)] = ransac_plane(P[left], thr, rng)
        if m.sum() < need:
            break
        left &= ~m
        _, n_s = fit_plane(P[m])
        a = angle_deg(n_s, n_t)
        kind = "parallel" if a <= max_dev_deg else "perpendicular" if a >= 90.0 - max_dev_deg else ""
        if not kind:
            rel.skipped.append({"points": int(m.sum()), "angle_deg": a})
            continue
        rel.static_ids.append(ids[m])
        rel.kinds.append(kind)
        rel.angles_deg.append(a)
        rel.ref_normals.append(n_s)
    if not rel.kinds:
        return None, ("no dominant static plane is within "
                      f"{max_dev_deg:g} degrees of parallel or perpendicular to the trajectory plane "
                      f"(angles {[round(s['angle_deg'], 1) for s in rel.skipped]})")
    return rel, ""


def deviation(rel: PlaneRelation, state: State) -> Array:
    """Deviation vector of `state` from the relation, in radians (small-angle): per parallel
    static plane the 3-vector n_traj x n_static (|.| = sin of the angle), per perpendicular
    one the scalar n_traj . n_static (= sin of the departure from 90 degrees). Planes are
    refitted to the same members; normals keep the sign of rel.ref_normals."""
    T = np.concatenate([state.splines[s].evaluate(t) for s, t in rel.traj_keys])[rel.traj_inlier]
    _, n_t = fit_plane(T)
    n_t = n_t if n_t @ rel.ref_normals[0] >= 0 else -n_t
    out = []
    for ids, kind, ref in zip(rel.static_ids, rel.kinds, rel.ref_normals[1:]):
        P = np.array([state.points[int(i)] for i in ids if int(i) in state.points])
        _, n_s = fit_plane(P)
        n_s = n_s if n_s @ ref >= 0 else -n_s
        out.append(np.cross(n_t, n_s) if kind == "parallel" else np.array([n_t @ n_s]))
    return np.concatenate(out)


def combine(deltas: Array, errors: Array, devs: Array | None, sigma_rad: float,
            flat_curvature: float = 0.0) -> tuple[float, float, dict]:
    """Minimiser of J(delta) = E(delta) + 0.5 |d(delta)|^2 / sigma^2 from samples at log-focal
    offsets `deltas`: E (the BA cost, 0.5 chi^2) fitted by a parabola (curvature clamped >= 0),
    d (deviation vectors [K x D], None: no prior) by a line.

    When the cost curvature (d^2 E / d delta^2) is below flat_curvature, the pair is on a flat
    valley (the focal is not observable from the reprojections): the cost's slope there comes
    from model errors (principal point held at the centre, distortion model, tracking bias),
    not from the focal, so the minimiser is the prior's root alone. Returns (delta*, 1-sigma of
    delta*, fit details); (nan, inf, ...) when neither term is curved."""
    deltas, errors = np.asarray(deltas, float), np.asarray(errors, float)
    A = np.column_stack([np.ones_like(deltas), deltas, deltas**2])
    e0, e1, e2 = np.linalg.lstsq(A, errors, rcond=None)[0]
    cost_c = 2 * max(e2, 0.0)
    fit = {"cost_slope": float(e1), "cost_curvature": float(cost_c)}
    if devs is None:
        prior_c, pd1 = 0.0, 0.0
    else:
        L = np.column_stack([np.ones_like(deltas), deltas])
        d0, d1 = np.linalg.lstsq(L, np.asarray(devs, float), rcond=None)[0]
        w = 1.0 / sigma_rad**2
        prior_c, pd1 = w * float(d1 @ d1), w * float(d0 @ d1)
        fit |= {"prior_curvature": prior_c, "deviation_slope_deg_per_pct": float(np.degrees(np.linalg.norm(d1)) / 100)}
    flat = cost_c < flat_curvature
    fit["cost_role"] = "flat valley: cost slope ignored" if flat else "combined"
    H = prior_c if flat else cost_c + prior_c
    if H <= 0:
        return float("nan"), float("inf"), fit
    x = -pd1 / H if flat else -(e1 + pd1) / H
    return float(x), float(1.0 / np.sqrt(H)), fit
