"""Tests of webcam3d.sync.cameras: the joint solve of the camera clocks and the cycle check of candidates."""

from __future__ import annotations

import pytest

from webcam3d.sync import solve_cameras


def _pair(rate, offset, s_rate=1e-6, s_off=1e-3):
    return dict(status="ok", rate=rate, offset_s=offset, sigma_rate=s_rate, sigma_offset_s=s_off, tau_mid_a=10.0)


def test_solve_cameras_chain_and_cycles():
    # true clocks: T = A_i tau_i + B_i
    A = {"c0": 1.0, "c1": 1.001, "c2": 0.999}
    B = {"c0": 0.0, "c1": 12.5, "c2": -40.0}
    fps = {"c0": 30.0, "c1": 25.0, "c2": 15.0}

    def rel(i, j):  # tau_j = rate tau_i + offset
        return _pair(A[i] / A[j], (B[i] - B[j]) / A[j])

    pairs = {("c0", "c1"): rel("c0", "c1"), ("c0", "c2"): rel("c0", "c2"), ("c1", "c2"): rel("c1", "c2")}
    out = solve_cameras(["c0", "c1", "c2"], fps, pairs)
    assert out["status"] == "ok"
    for c in A:
        assert out["cameras"][c]["alpha"] == pytest.approx(A[c] / fps[c], rel=1e-9)
        assert out["cameras"][c]["beta"] == pytest.approx(B[c], abs=1e-6)
    assert len(out["cycle_residuals"]) == 1 and abs(out["cycle_residuals"][0]["offset_residual_s"]) < 1e-9
    # a wrong pair is detected by the cycle and dropped
    bad = dict(pairs)
    bad[("c1", "c2")] = _pair(pairs[("c1", "c2")]["rate"], pairs[("c1", "c2")]["offset_s"] + 3.0)
    out = solve_cameras(["c0", "c1", "c2"], fps, bad)
    assert abs(out["cycle_residuals"][0]["offset_residual_s"]) == pytest.approx(3.0, abs=1e-6) or out["pairs_rejected"]
    # missing link: camera fails, not invented
    out = solve_cameras(["c0", "c1", "c2"], fps, {("c0", "c1"): pairs[("c0", "c1")]})
    assert out["cameras"]["c2"]["status"] == "failed" and out["status"] == "unreliable"


def _four_cameras():
    """True clocks T = A_i tau_i + B_i of four cameras, and the exact pair mapping rel(i, j)."""
    A = {"c0": 1.0, "c1": 1.0005, "c2": 0.9995, "c3": 1.0}
    B = {"c0": 0.0, "c1": 12.5, "c2": -40.0, "c3": 3.25}
    fps = {"c0": 30.0, "c1": 30.0, "c2": 29.97, "c3": 25.0}

    def rel(i, j, extra_s=0.0, status="ok"):  # tau_j = rate tau_i + offset (+ an error)
        return _pair(A[i] / A[j], (B[i] - B[j]) / A[j] + extra_s) | {"status": status}
    return A, B, fps, rel


def _candidate(rec, peak_ratio=1.5):
    """A failed (ambiguous) pair record carrying rec as its candidate, as sync_pair writes it."""
    return {"status": "failed", "reason": "ambiguous offset", "candidate": rec | {"status": "unreliable",
                                                                               "peak_ratio": peak_ratio}}


def test_check_candidates_accepts_right_rejects_wrong():
    """One right and one wrong candidate among ok pairs: the right one closes its triangles, the
    wrong one (3 s off) contradicts a triangle of two ok pairs."""
    from webcam3d.sync import check_candidates

    A, B, fps, rel = _four_cameras()
    ok = {("c0", "c1"): rel("c0", "c1"), ("c1", "c2"): rel("c1", "c2"), ("c0", "c3"): rel("c0", "c3"),
          ("c2", "c3"): rel("c2", "c3")}
    cand = {("c0", "c2"): rel("c0", "c2", 0.01, "unreliable"), ("c1", "c3"): rel("c1", "c3", 3.0, "unreliable")}
    out = check_candidates(fps, ok, cand, tol_frames=1.0)
    right, wrong = out[("c0", "c2")], out[("c1", "c3")]
    assert right["accepted"] and "closes" in right["reason"]
    assert {t["via"] for t in right["triangles"]} == {"c1", "c3"}
    # 0.01 s of error is 0.3 frames at 30 fps, in every triangle
    assert all(abs(t["residual_frames"]) == pytest.approx(0.3, abs=1e-6) for t in right["triangles"])
    assert not wrong["accepted"] and "contradicts" in wrong["reason"]
    assert max(abs(t["residual_frames"]) for t in wrong["triangles"]) == pytest.approx(90.0, rel=1e-6)
    # the tolerance is in frames: 0.3 frames is too much for 0.2
    assert not check_candidates(fps, ok, cand, tol_frames=0.2)[("c0", "c2")]["accepted"]


def test_check_candidates_needs_a_triangle():
    """Two cameras: no triangle, a candidate is never accepted."""
    from webcam3d.sync import check_candidates

    A, B, fps, rel = _four_cameras()
    out = check_candidates(fps, {}, {("c0", "c1"): rel("c0", "c1", 0.0, "unreliable")})
    assert not out[("c0", "c1")]["accepted"] and out[("c0", "c1")]["triangles"] == []


def test_solve_cameras_cycle_consistent_candidates():
    """Every pair of four cameras only a candidate (peaks below the
    threshold), one of them wrong. The five right ones close triangles among themselves and sync
    every camera exactly; the wrong one is rejected and reported; two cameras stay failed."""
    A, B, fps, rel = _four_cameras()
    cams = ["c0", "c1", "c2", "c3"]
    pairs = {(a, b): _candidate(rel(a, b)) for i, a in enumerate(cams) for b in cams[i + 1:]}
    pairs[("c1", "c3")] = _candidate(rel("c1", "c3", -7.5))  # a wrong peak
    out = solve_cameras(cams, fps, pairs)
    assert out["status"] == "ok"
    assert out["pairs_accepted_by_cycles"] == ["c0__c1", "c0__c2", "c0__c3", "c1__c2", "c2__c3"]
    assert not out["candidates"]["c1__c3"]["accepted"] and "c1__c3" not in out["pairs_used"]
    for c in cams:
        assert out["cameras"][c]["alpha"] == pytest.approx(A[c] / fps[c], rel=1e-9)
        assert out["cameras"][c]["beta"] == pytest.approx(B[c], abs=1e-6)
    assert "cycle consistency" in out["cameras"]["c1"]["reason"]
    # one pair, a candidate only -> nothing accepted, the camera fails as without the candidate
    two = solve_cameras(["c0", "c1"], fps, {("c0", "c1"): pairs[("c0", "c1")]})
    assert two["status"] == "failed" and two["cameras"]["c1"]["status"] == "failed"
    assert two["pairs_accepted_by_cycles"] == [] and not two["candidates"]["c0__c1"]["accepted"]
    plain = solve_cameras(["c0", "c1"], fps, {("c0", "c1"): {"status": "failed", "reason": "ambiguous offset"}})
    assert {k: two[k] for k in ("cameras", "status", "pairs_used")} == {k: plain[k] for k in ("cameras", "status", "pairs_used")}
