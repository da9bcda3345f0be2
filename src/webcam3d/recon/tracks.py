"""Two-view correspondences of a reconstruction problem: the static tracks two cameras share,
and synchronised dynamic correspondences from 2D tracks interpolated at each other's times."""

from __future__ import annotations

import numpy as np

from webcam3d.recon import geometry as geo
from webcam3d.recon.problem import Problem

Array = np.ndarray


class Tracks2D:
    """Per (object, camera) sorted 2D tracks of the dynamic observations, for interpolation."""

    def __init__(self, problem: Problem, max_gap_s: float):
        dyn = problem.dynamic
        self.tracks: dict[tuple[int, int], tuple[Array, Array, Array]] = {}
        self.gap = {c: max(1.01, max_gap_s * problem.cams[c].fps) for c in range(len(problem.cams))}
        for key in set(zip(dyn.object_id.tolist(), dyn.cam.tolist())):
            rows = np.flatnonzero((dyn.object_id == key[0]) & (dyn.cam == key[1]))
            rows = rows[np.argsort(dyn.frame[rows])]
            self.tracks[key] = (dyn.frame[rows].astype(float), dyn.uv[rows], rows)

    def at_times(self, obj: int, cam: int, t: Array, sync: tuple[float, float], inlier: Array | None = None) -> Array:
        """Interpolated distorted pixels [Q x 2] of object `obj` in camera `cam` at reference times t."""
        if (obj, cam) not in self.tracks:
            return np.full((len(t), 2), np.nan)
        fr, uv, rows = self.tracks[(obj, cam)]
        if inlier is not None:
            keep = inlier[rows]
            fr, uv = fr[keep], uv[keep]
        a, b = sync
        return geo.interpolate_track(fr, uv, (np.asarray(t) - b) / a, self.gap[cam])


def dynamic_pair_correspondences(problem: Problem, tracks: Tracks2D, a: int, b: int,
                                 sync: dict[int, tuple[float, float]]) -> tuple[Array, Array]:
    """Synchronised correspondences: observations of a with b's track interpolated at their times."""
    dyn = problem.dynamic
    xa, xb = [], []
    for obj in np.unique(dyn.object_id[dyn.cam == a]):
        if (obj, b) not in tracks.tracks:
            continue
        fr, uv, _ = tracks.tracks[(int(obj), a)]
        t = sync[a][0] * fr + sync[a][1]
        ub = tracks.at_times(int(obj), b, t, sync[b])
        ok = np.isfinite(ub).all(1)
        xa.append(uv[ok])
        xb.append(ub[ok])
    if not xa:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.concatenate(xa), np.concatenate(xb)


def static_pair_correspondences(problem: Problem, a: int, b: int) -> tuple[Array, Array, Array]:
    """(point ids, uv in a, uv in b) of static tracks seen by both cameras."""
    st = problem.static
    ma, mb = st.cam == a, st.cam == b
    pa = dict(zip(st.point_id[ma].tolist(), st.uv[ma]))
    pb = dict(zip(st.point_id[mb].tolist(), st.uv[mb]))
    common = sorted(set(pa) & set(pb))
    if not common:
        return np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2))
    return np.array(common), np.array([pa[p] for p in common]), np.array([pb[p] for p in common])
