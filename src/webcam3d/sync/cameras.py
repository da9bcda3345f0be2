"""One clock mapping per camera from the pairwise sync records (solve_cameras): weighted least
squares over the "ok" pairs and the candidate edges of ambiguous pairs that close triangles of
pairs (check_candidates), dropping pairs with large residuals one at a time."""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)
Array = np.ndarray


def invert_pair(rec: dict) -> tuple[float, float]:
    """(a', b') of the inverse mapping frame_a = a' frame_b + b' for a pair record."""
    return 1.0 / rec["a"], -rec["b"] / rec["a"]


def _edge(E: dict, ci: str, cj: str) -> tuple[float, float] | None:
    """(rate, offset) of tau_j = rate tau_i + offset from the pair records E (either direction)."""
    if (ci, cj) in E:
        return E[(ci, cj)]["rate"], E[(ci, cj)]["offset_s"]
    if (cj, ci) in E:
        r = E[(cj, ci)]
        return 1.0 / r["rate"], -r["offset_s"] / r["rate"]
    return None


def check_candidates(fps: dict[str, float], ok: dict[tuple[str, str], dict], cand: dict[tuple[str, str], dict],
                     tol_frames: float = 2.0) -> dict[tuple[str, str], dict]:
    """Cycle-consistency check of candidate edges (the refined best peaks of ambiguous pairs).

    ok / cand: {(camera_a, camera_b): record with rate, offset_s (tau_b = rate tau_a + offset, own
    clocks in s) and tau_mid_a (middle of the pair's overlap on a's clock)}. For a candidate (i, j)
    every third camera k with edges (i, k) and (k, j) in ok or cand closes a triangle: the mapping
    i -> k -> j against i -> j at tau_mid_a, in frames of the triangle's fastest camera. A wrong
    peak closes a triangle only if another edge is wrong by the opposite amount. Accepted: at
    least one triangle closes within tol_frames and no triangle whose two other edges are both
    "ok" misses it. Two cameras: no triangle, nothing accepted.
    Returns {pair: {accepted, reason, peak_ratio, triangles: [{via, residual_frames, closes,
    other_edges_ok}]}}."""
    E = ok | cand
    out = {}
    for (ci, cj), r in cand.items():
        tri = []
        t = float(r.get("tau_mid_a", 0.0))
        direct = r["rate"] * t + r["offset_s"]
        for ck in sorted({c for e in E for c in e} - {ci, cj}):
            e1, e2 = _edge(E, ci, ck), _edge(E, ck, cj)
            if e1 is None or e2 is None:
                continue
            via = e2[0] * (e1[0] * t + e1[1]) + e2[1]
            res = (via - direct) * max(fps[ci], fps[cj], fps[ck])
            others_ok = _edge(ok, ci, ck) is not None and _edge(ok, ck, cj) is not None
            tri.append(dict(via=ck, residual_frames=float(res), closes=bool(abs(res) <= tol_frames),
                            other_edges_ok=bool(others_ok)))
        closes = [x for x in tri if x["closes"]]
        contra = [x for x in tri if not x["closes"] and x["other_edges_ok"]]
        if not tri:
            why = "no triangle with other edges: the candidate cannot be checked"
        elif contra:
            why = ("contradicts the ok pairs via " + ", ".join(f"{x['via']}: {x['residual_frames']:+.2f}" for x in contra)
                   + f" frames (> {tol_frames})")
        elif not closes:
            why = (f"closes no triangle within {tol_frames} frames (via "
                   + ", ".join(f"{x['via']}: {x['residual_frames']:+.2f}" for x in tri) + ")")
        else:
            why = ("closes the triangles via " + ", ".join(f"{x['via']} ({x['residual_frames']:+.3f} frames)"
                                                          for x in closes) + f" within {tol_frames} frames")
        acc = bool(closes) and not contra
        log.info("sync candidate %s__%s (peak ratio %.2f): %s, %s", ci, cj, r.get("peak_ratio", float("nan")),
                 "accepted" if acc else "rejected", why)
        out[(ci, cj)] = dict(accepted=acc, reason=why, peak_ratio=r.get("peak_ratio"), triangles=tri)
    return out


def solve_cameras(
    cameras: list[str],
    fps: dict[str, float],
    pairs: dict[tuple[str, str], dict],
    max_residual_frames: float = 2.0,
    cycle_tol_frames: float = 2.0,
) -> dict:
    """One clock mapping per camera from the pairwise results (reference = cameras[0]).

    Camera clocks tau_i = frame / fps_i; reference time T = A_i tau_i + B_i (A_ref = 1, B_ref = 0).
    A pair (i, j) with tau_j = rate tau_i + offset gives A_i = A_j rate and B_i = A_j offset + B_j.
    log A and then B are solved by weighted linear least squares over the "ok" pairs and the
    candidate edges accepted by cycle consistency (check_candidates: the refined best peak of an
    ambiguous pair, sync_pair's `candidate`, is used only when it closes a triangle with other
    edges within cycle_tol_frames and contradicts no triangle of two "ok" pairs); pairs whose
    residual exceeds max_residual_frames (frames of the faster camera) are dropped one at a time.
    Returns per camera alpha (= A_i / fps_i), beta (= B_i), sigma_beta, status, reason, plus the
    pairs used and rejected, the candidates with their triangles, per-pair residuals and the
    cycle residuals of every triangle.
    """
    idx = {c: n for n, c in enumerate(cameras)}
    ok = {k: v for k, v in pairs.items() if v.get("status") == "ok" and k[0] in idx and k[1] in idx}
    cand = {k: v["candidate"] for k, v in pairs.items()
            if v.get("status") != "ok" and k[0] in idx and k[1] in idx
            and (v.get("candidate") or {}).get("status") == "unreliable"}
    checks = check_candidates(fps, ok, cand, cycle_tol_frames)
    accepted = {k: cand[k] for k, c in checks.items() if c["accepted"]}
    ok = ok | accepted
    A, B, used, rejected = _drop_outliers(cameras, idx, fps, dict(ok), max_residual_frames)
    reach = _connected(cameras, used)
    per_cam = {}
    for c in cameras:
        i = idx[c]
        if c in reach:
            per_cam[c] = dict(alpha=A[i] / fps[c], beta=B[i], fps=fps[c], status="ok", reason="")
        else:
            per_cam[c] = dict(alpha=None, beta=None, fps=fps[c], status="failed",
                              reason=f"no successful sync chain to the reference camera {cameras[0]}")
    cycles = _cycle_residuals(cameras, fps, ok)
    direct = _connected(cameras, {k: v for k, v in used.items() if k not in accepted}) if accepted else reach
    for c in cameras:
        if per_cam[c]["status"] == "ok" and c != cameras[0] and c not in direct:
            per_cam[c]["reason"] = "synchronised through candidate edges accepted by cycle consistency"
    return dict(
        reference=cameras[0],
        cameras=per_cam,
        pairs_used=sorted("__".join(k) for k in used),
        pairs_rejected=rejected,
        pairs_failed={"__".join(k): v.get("reason", "") for k, v in pairs.items() if v.get("status") != "ok"},
        pairs_accepted_by_cycles=sorted("__".join(k) for k in accepted if k in used),
        candidates={"__".join(k): v for k, v in checks.items()},
        cycle_tol_frames=cycle_tol_frames,
        pair_residuals={"__".join(k): v for k, v in _pair_residuals(idx, fps, A, B, used).items()},
        cycle_residuals=cycles,
        status="ok" if all(v["status"] == "ok" for v in per_cam.values()) else ("failed" if len(reach) == 1 else "unreliable"),
        convention="frame j of camera i is at t = alpha_i * j + beta_i seconds on the reference clock",
    )


def _drop_outliers(cameras: list[str], idx: dict[str, int], fps: dict[str, float], used: dict,
                   max_residual_frames: float) -> tuple[Array, Array, dict, dict[str, str]]:
    """Solve over the pairs `used`, dropping the pair with the largest residual (frames of its
    faster camera) while it exceeds max_residual_frames and is not the only link of a camera:
    (A, B, pairs used, {pair: why rejected})."""
    rejected: dict[str, str] = {}
    while True:
        A, B = _solve_clocks(cameras, idx, used)
        res = _pair_residuals(idx, fps, A, B, used)
        worst = max(res, key=lambda k: abs(res[k]["offset_residual_frames"]), default=None)
        if worst is None or abs(res[worst]["offset_residual_frames"]) <= max_residual_frames:
            break
        trial = {k: v for k, v in used.items() if k != worst}
        if _connected(cameras, trial) != _connected(cameras, used):
            break  # cannot drop the only link of a camera
        rejected["__".join(worst)] = f"residual {res[worst]['offset_residual_frames']:.2f} frames in the joint solve"
        used = trial
    return A, B, used, rejected


def _solve_clocks(cameras: list[str], idx: dict[str, int], use: dict) -> tuple[Array, Array]:
    """Weighted least squares of log A, then of B, over the pair records `use` (reference gauge:
    A_0 = 1, B_0 = 0): (A [n], B [n])."""
    n = len(cameras)
    rows_a, rhs_a, w_a, rows_b = [], [], [], []
    for (ci, cj), r in use.items():
        i, j = idx[ci], idx[cj]
        row = np.zeros(n)
        row[i], row[j] = 1.0, -1.0
        rows_a.append(row)
        rhs_a.append(np.log(r["rate"]))
        sr = r.get("sigma_rate") or 1e-4
        w_a.append(1.0 / max(sr, 1e-7))
        rows_b.append((i, j, r))
    # reference gauge
    g = np.zeros(n)
    g[0] = 1.0
    Aa = np.vstack(rows_a + [g]) if rows_a else g[None]
    wa = np.r_[w_a, 1e6] if rows_a else np.array([1e6])
    la = np.linalg.lstsq(Aa * wa[:, None], np.r_[rhs_a, 0.0] * wa, rcond=None)[0]
    A = np.exp(la)
    Ab, rb, wb = [], [], []
    for i, j, r in rows_b:
        row = np.zeros(n)
        row[i], row[j] = 1.0, -1.0  # B_i - B_j = A_j offset
        Ab.append(row)
        rb.append(A[j] * r["offset_s"])
        so = r.get("sigma_offset_s") or 1e-3
        wb.append(1.0 / max(so * A[j], 1e-6))
    Bm = np.vstack(Ab + [g]) if Ab else g[None]
    wbb = np.r_[wb, 1e6] if Ab else np.array([1e6])
    sol = np.linalg.lstsq(Bm * wbb[:, None], np.r_[rb, 0.0] * wbb, rcond=None)
    B = sol[0]
    return A, B


def _connected(cameras: list[str], use) -> set[str]:
    """The cameras linked to the reference cameras[0] by the pairs `use`."""
    seen, stack = {cameras[0]}, [cameras[0]]
    while stack:
        c = stack.pop()
        for a, b in use:
            for x, y in ((a, b), (b, a)):
                if x == c and y not in seen:
                    seen.add(y)
                    stack.append(y)
    return seen


def _pair_residuals(idx: dict[str, int], fps: dict[str, float], A: Array, B: Array, use: dict) -> dict:
    """Per pair: the solved mapping against the pair's own at the middle of its overlap (offset
    residual in s and in frames of the faster camera, rate residual)."""
    out = {}
    for (ci, cj), r in use.items():
        i, j = idx[ci], idx[cj]
        # predicted tau_j at the middle of the overlap of tau_i: from T = A_i tau_i + B_i = A_j tau_j + B_j
        tau_i = r.get("tau_mid_a", 0.0)
        pred = (A[i] * tau_i + B[i] - B[j]) / A[j]
        meas = r["rate"] * tau_i + r["offset_s"]
        fmax = max(fps[ci], fps[cj])
        out[(ci, cj)] = dict(
            offset_residual_s=float(pred - meas),
            offset_residual_frames=float((pred - meas) * fmax),
            rate_residual=float(A[i] / A[j] - r["rate"]),
        )
    return out


def _cycle_residuals(cameras: list[str], fps: dict[str, float], ok: dict) -> list[dict]:
    """Cycle residuals over the triangles of successful pairs ok (accepted candidates too, pairs
    rejected by the joint solve included): i -> j -> k against i -> k, at tau_i = 0."""
    cycles = []
    for n1 in range(len(cameras)):
        for n2 in range(n1 + 1, len(cameras)):
            for n3 in range(n2 + 1, len(cameras)):
                ci, cj, ck = cameras[n1], cameras[n2], cameras[n3]
                m_ij, m_jk, m_ik = _edge(ok, ci, cj), _edge(ok, cj, ck), _edge(ok, ci, ck)
                if None in (m_ij, m_jk, m_ik):
                    continue
                rate = m_jk[0] * m_ij[0]
                off = m_jk[0] * m_ij[1] + m_jk[1]
                cycles.append(dict(
                    cameras=[ci, cj, ck],
                    offset_residual_s=float(off - m_ik[1]),
                    offset_residual_frames=float((off - m_ik[1]) * fps[ck]),
                    rate_residual=float(rate - m_ik[0]),
                ))
    return cycles
