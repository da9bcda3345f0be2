"""Analytic Jacobians of the vectorised factors against numerical ones."""

import gtsam
import numpy as np
import pytest

from webcam3d.recon import factors as F
from webcam3d.recon.spline import Spline, basis, fit_spline


def numerical_jacobians(factor, values, eps=1e-6):
    """Central differences in the tangent space of every key of `factor`."""
    keys = factor.keys()
    e0 = factor.unwhitenedError(values)
    out = []
    for key in keys:
        if values.exists(key) is False:
            raise KeyError(key)
        dim = values.atPose3(key).Logmap(values.atPose3(key)).size if gtsam.Symbol(key).chr() == ord("x") else None
        dim = 6 if gtsam.Symbol(key).chr() == ord("x") else len(np.atleast_1d(_vec(values, key)))
        J = np.zeros((len(e0), dim))
        for d in range(dim):
            delta = np.zeros(dim)
            delta[d] = eps
            vp, vm = gtsam.Values(values), gtsam.Values(values)
            _retract(vp, key, delta)
            _retract(vm, key, -delta)
            J[:, d] = (factor.unwhitenedError(vp) - factor.unwhitenedError(vm)) / (2 * eps)
        out.append(J)
    return out


def _vec(values, key):
    c = chr(gtsam.Symbol(key).chr())
    return values.atPoint3(key) if c in "pc" else values.atVector(key)


def _retract(values, key, delta):
    c = chr(gtsam.Symbol(key).chr())
    if c == "x":
        values.update(key, values.atPose3(key).retract(delta))
    elif c in "pc":
        values.update(key, values.atPoint3(key) + delta)
    else:
        values.update(key, values.atVector(key) + delta)


def analytic_jacobians(factor, values):
    lin = factor.linearize(values)
    A, _ = lin.jacobian()
    dims = [6 if chr(gtsam.Symbol(k).chr()) == "x" else len(np.atleast_1d(_vec(values, k))) for k in factor.keys()]
    cols = np.cumsum([0] + dims)
    return [A[:, cols[i] : cols[i + 1]] for i in range(len(dims))]


def _values(rng, ncam=2, npts=5, nctrl=0):
    v = gtsam.Values()
    for c in range(ncam):
        R = gtsam.Rot3.Expmap(rng.normal(0, 0.2, 3))
        v.insert(F.pose_key(c), gtsam.Pose3(R, rng.normal(0, 0.3, 3) + [0, 0, 0.5]))
        v.insert(F.intr_key(c), np.array([800.0 + 50 * c, 320.0, 240.0, 0.15 - 0.3 * c]))
        v.insert(F.sync_key(c), np.array([1 / 25.0, 0.3]))
    for p in range(npts):
        v.insert(F.point_key(p), rng.normal(0, 1, 3) + [0, 0, 8])
    for j in range(nctrl):
        v.insert(F.ctrl_key(0, j), np.array([np.sin(j), np.cos(j), 8 + 0.1 * j]))
    return v


def test_projection_matches_camera_module():
    from webcam3d.camera import Camera, Intrinsics, Pose

    rng = np.random.default_rng(0)
    pose = Pose.look_at([0, -10, 2], [0, 0, 0])
    cam = Camera("a", Intrinsics(640, 480, 700, 330, 250, 0.2), pose)
    X = rng.normal(0, 1, (20, 3))
    uv_ref, _ = cam.project(X)
    uv = F.project(pose.R, pose.t, np.array(cam.intrinsics.params), X)
    np.testing.assert_allclose(uv, uv_ref, atol=1e-9)


def test_static_factor_jacobians():
    rng = np.random.default_rng(1)
    v = _values(rng)
    obs = rng.normal([320, 240], 60, (2, 5, 2))
    fac = F.static_factor([0, 1], list(range(5)), obs, F.Robust(1.5, "none"))
    for Ja, Jn in zip(analytic_jacobians(fac, v), numerical_jacobians(fac, v)):
        np.testing.assert_allclose(Ja, Jn, rtol=1e-4, atol=1e-5 * np.abs(Jn).max())


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_robust_factor_jacobians_and_cost(loss):
    """Robust residuals: exact Jacobians (numerical check) and 0.5 |e|^2 = rho per observation."""
    rng = np.random.default_rng(4)
    v = _values(rng)
    X = np.array([v.atPoint3(F.point_key(p)) for p in range(5)])
    obs = np.stack([F.project(v.atPose3(F.pose_key(c)).rotation().matrix(), v.atPose3(F.pose_key(c)).translation(),
                              v.atVector(F.intr_key(c)), X) for c in range(2)])
    obs += rng.normal(0, 1, obs.shape) * np.array([0.5, 20])[rng.integers(0, 2, (2, 5))][..., None]
    fac = F.static_factor([0, 1], list(range(5)), obs, F.Robust(1.5, loss, 2.0))
    plain = F.static_factor([0, 1], list(range(5)), obs, F.Robust(1.5, "none"))
    s = np.linalg.norm(plain.unwhitenedError(v).reshape(-1, 2), axis=1)
    assert (s > 2).any() and (s < 2).any()
    rho = np.where(s <= 2, 0.5 * s**2, 2 * s - 2) if loss == "huber" else 2.0 * np.log1p((s / 2) ** 2)
    np.testing.assert_allclose(0.5 * np.sum(fac.unwhitenedError(v).reshape(-1, 2) ** 2, axis=1), rho, rtol=1e-9)
    for a, n in zip(analytic_jacobians(fac, v), numerical_jacobians(fac, v)):
        np.testing.assert_allclose(a, n, rtol=1e-4, atol=1e-5 * max(np.abs(n).max(), 1))


@pytest.mark.parametrize("sync", [None, (1 / 25.0, 0.3)])
def test_spline_factor_jacobians(sync):
    rng = np.random.default_rng(2)
    v = _values(rng, nctrl=12)
    frames = np.arange(10, 50, 3.0)
    obs = rng.normal([320, 240], 30, (len(frames), 2))
    seg = F.SplineSegment(cam=1, spline=0, first=2, m=8, t0=0.0, h=0.5, n=12, frames=frames, obs=obs, sync=sync)
    fac = F.spline_factor(seg, F.Robust(1.0, "huber", 5.0))
    Ja, Jn = analytic_jacobians(fac, v), numerical_jacobians(fac, v)
    assert len(Ja) == 2 + (sync is None) + 8
    for a, n in zip(Ja, Jn):
        np.testing.assert_allclose(a, n, rtol=1e-4, atol=1e-5 * max(np.abs(n).max(), 1))


def test_motion_and_scale_jacobians():
    rng = np.random.default_rng(3)
    v = _values(rng, nctrl=6)
    for fac in (F.motion_prior_factor(0, 0, 6, 2.0), F.scale_factor(1, np.zeros(3), 2.0, 0.01)):
        for a, n in zip(analytic_jacobians(fac, v), numerical_jacobians(fac, v)):
            np.testing.assert_allclose(a, n, rtol=1e-5, atol=1e-6)


def test_spline_basis_and_fit():
    t = np.linspace(0, 10, 400)
    X = np.column_stack([np.sin(t), np.cos(0.5 * t), 0.1 * t**2])
    sp = fit_spline(t, X, h=0.25, smooth=1e-6)
    assert np.abs(sp.evaluate(t) - X).max() < 1e-3
    V = np.column_stack([np.cos(t), -0.5 * np.sin(0.5 * t), 0.2 * t])
    assert np.abs(sp.velocity(t[5:-5]) - V[5:-5]).max() < 1e-2
    idx, B, dB = basis(np.array([0.0, 0.3, 9.99]), 0.0, 0.25, sp.n)
    np.testing.assert_allclose(B.sum(1), 1.0)
    np.testing.assert_allclose(dB.sum(1), 0.0, atol=1e-12)
    with pytest.raises(ValueError):
        fit_spline(t[:1], X[:1], h=0.25)


def test_batched_factors_match_direct_path():
    """Factors fed by a Batch give the same errors and Jacobians as their own direct path,
    and fall back to it for any other Values."""
    from webcam3d.recon.batch import Batch, SplineRows, StaticRows

    rng = np.random.default_rng(4)
    v = _values(rng, npts=3, nctrl=12)
    rob = F.Robust(1.0, "huber", 5.0)
    batch = Batch(rob)
    # static: point 0 in cams 0, 1; point 1 in cam 1 only; point 2 in cams 0, 1
    cams = [[0, 1], [1], [0, 1]]
    rows, uv, view, keys = [], [], [], []
    for p, cs in enumerate(cams):
        for j, c in enumerate(cs):
            rows.append(c), view.append(j), keys.append(F.point_key(p)), uv.append(rng.normal([320, 240], 40))
    batch.static = StaticRows(np.array(rows), np.array(keys), np.array(uv), np.array(view))
    starts = np.r_[0, np.cumsum([len(c) for c in cams])]
    obs = np.array(uv)
    stat = [(F.static_factor(cs, [p], obs[starts[p]:starts[p + 1], None], rob, batch, (starts[p], starts[p + 1])),
             F.static_factor(cs, [p], obs[starts[p]:starts[p + 1], None], rob)) for p, cs in enumerate(cams)]
    frames = np.arange(10, 40, 2.0)
    seg = F.SplineSegment(cam=1, spline=0, first=2, m=6, t0=0.0, h=0.5, n=12, frames=frames,
                          obs=rng.normal([320, 240], 30, (len(frames), 2)), sync=None)
    N = len(frames)
    batch.spline = SplineRows(cam=np.full(N, 1), frame=frames, uv=seg.obs, t0=np.zeros(N), h=np.full(N, 0.5),
                              n=np.full(N, 12), win_first=np.full(N, 2), win_m=np.full(N, 6), ctrl_off=np.zeros(N, int),
                              ctrl_keys=[F.ctrl_key(0, j) for j in range(12)], sync_var={1: True}, fixed_sync={})
    spl = [(F.spline_factor(seg, rob, batch, (0, N)), F.spline_factor(seg, rob))]
    batch.evaluate(v, jac=True)
    for fb, fd in stat + spl:
        np.testing.assert_allclose(fb.unwhitenedError(v), fd.unwhitenedError(v), rtol=1e-12, atol=1e-9)
        for a, b in zip(analytic_jacobians(fb, v), analytic_jacobians(fd, v)):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-9)
    g = gtsam.NonlinearFactorGraph()
    for fb, _ in stat + spl:
        g.add(fb)
    assert abs(batch.error() - g.error(v)) < 1e-9 * max(1.0, g.error(v))
    # another Values: the batch is not used (direct path), results still right
    w = gtsam.Values(v)
    w.update(F.point_key(0), v.atPoint3(F.point_key(0)) + 0.1)
    fb, fd = stat[0]
    assert not np.allclose(fb.unwhitenedError(w), fb.unwhitenedError(v))
    np.testing.assert_allclose(fb.unwhitenedError(w), fd.unwhitenedError(w))


def test_linear_motion_prior_matches_custom_factor():
    """The built-in (LinearContainerFactor) motion prior gives the CustomFactor's error and
    linearisation at values far from its origin."""
    rng = np.random.default_rng(5)
    v = gtsam.Values()
    for j in range(9):
        v.insert(F.ctrl_key(3, j), rng.normal(0, 10, 3))
    for first, m in ((0, 9), (2, 5)):
        custom = F.motion_prior_factor(3, first, m, 0.7)
        lin = F.linear_motion_prior_factor(3, first, m, 0.7)
        assert list(lin.keys()) == list(custom.keys())
        assert custom.error(v) > 1.0
        np.testing.assert_allclose(lin.error(v), custom.error(v), rtol=1e-12)
        A1, b1 = custom.linearize(v).jacobian()
        A2, b2 = lin.linearize(v).jacobian()
        np.testing.assert_allclose(A2, A1, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b2, b1, rtol=1e-10, atol=1e-10)


def test_point3_rows_reads_points_in_any_key_order():
    """batch._point3_rows returns the Point3 values of the asked keys (any order, a subset),
    next to other variable types, as atPoint3 does."""
    from webcam3d.recon.batch import _point3_rows

    rng = np.random.default_rng(6)
    v = _values(rng, npts=7, nctrl=11)
    keys = [F.ctrl_key(0, 10), F.point_key(3), F.ctrl_key(0, 0), F.point_key(0), F.ctrl_key(0, 5)]
    want = np.array([v.atPoint3(k) for k in keys])
    np.testing.assert_array_equal(_point3_rows(v, keys), want)
    np.testing.assert_array_equal(_point3_rows(v, np.array(keys[::-1])), want[::-1])


def test_motion_prior_templates_rekeyed_per_spline():
    """Factors from the cached template carry their own keys and weight; the matrix is their Jacobian."""
    rng = np.random.default_rng(7)
    v = gtsam.Values()
    for s in (1, 2):
        for j in range(8):
            v.insert(F.ctrl_key(s, j), rng.normal(0, 5, 3))
    a, b = F.linear_motion_prior_factor(1, 2, 6, 0.5), F.linear_motion_prior_factor(2, 0, 6, 0.5)
    c = F.linear_motion_prior_factor(2, 0, 6, 2.0)
    assert list(a.keys()) == [F.ctrl_key(1, 2 + i) for i in range(6)]
    assert list(b.keys()) == [F.ctrl_key(2, i) for i in range(6)]
    np.testing.assert_allclose(a.error(v), F.motion_prior_factor(1, 2, 6, 0.5).error(v), rtol=1e-12)
    np.testing.assert_allclose(c.error(v), 16 * b.error(v), rtol=1e-12)
    x = np.concatenate([v.atPoint3(k) for k in b.keys()])
    np.testing.assert_allclose(0.5 * np.sum((F.motion_prior_matrix(6, 0.5) @ x) ** 2), b.error(v), rtol=1e-12)
