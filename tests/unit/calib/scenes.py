"""Synthetic scenes for the calibration tests: a room corner with checkerboards on the floor
(z=0) and two walls (x=0, y=0), seen by a division-model camera (single view); camera pairs
with exact or noisy correspondences (two views)."""

from __future__ import annotations

import numpy as np

from webcam3d.camera import Camera, Intrinsics, Pose


def corner_camera(width=800, height=600, f=520.0, k=-0.2, centre=(5.0, 4.0, 1.6), target=(0.0, 0.0, 1.1)) -> Camera:
    return Camera("c", Intrinsics.centred(width, height, f, k), Pose.look_at(centre, target))


def render_corner(cam: Camera, square=0.5, supersample=2, extent=8.0) -> np.ndarray:
    """Grey uint8 image [H x W] of the checkerboard room corner (ray cast, anti-aliased)."""
    i = cam.intrinsics
    ss = supersample
    u = (np.arange(i.width * ss) + 0.5) / ss
    v = (np.arange(i.height * ss) + 0.5) / ss
    uv = np.stack(np.meshgrid(u, v), -1).reshape(-1, 2)
    d_cam = i.rays(uv)
    d = d_cam @ cam.pose.R  # world directions
    o = cam.pose.centre
    best_t = np.full(len(d), np.inf)
    val = np.full(len(d), 0.5)
    for axis, base in ((0, 0.25), (1, 0.45), (2, 0.65)):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -o[axis] / d[:, axis]
        P = o + t[:, None] * d
        others = [a for a in range(3) if a != axis]
        ok = (t > 0) & np.all((P[:, others] >= 0) & (P[:, others] <= extent), axis=1) & (t < best_t)
        parity = (np.floor(P[:, others[0]] / square) + np.floor(P[:, others[1]] / square)) % 2
        best_t = np.where(ok, t, best_t)
        val = np.where(ok, base + 0.3 * parity, val)
    img = val.reshape(i.height, ss, i.width, ss).mean(axis=(1, 3)) if False else val.reshape(i.height * ss, i.width * ss)
    img = img.reshape(i.height, ss, i.width, ss).mean(axis=(1, 3))
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def corner_line_arcs(cam: Camera, square=0.5, extent=8.0, n=60, noise=0.0, seed=0) -> list[np.ndarray]:
    """Exact (optionally noisy) distorted-pixel samples [n x 2] of the checkerboard grid lines
    that the camera sees in full length inside the image."""
    rng = np.random.default_rng(seed)
    arcs = []
    ticks = np.arange(square, extent, square)
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for run, fixed in ((others[0], others[1]), (others[1], others[0])):
            for c in ticks:
                s = np.linspace(0.0, extent, 400)
                X = np.zeros((len(s), 3))
                X[:, run] = s
                X[:, fixed] = c
                uv, z = cam.project(X)
                ok = cam.in_image(uv, margin=5) & (z > 0)
                if ok.sum() < 40:
                    continue
                seg = uv[ok]
                sel = np.linspace(0, len(seg) - 1, n).astype(int)
                arcs.append(seg[sel] + rng.normal(0, noise, (n, 2)) if noise else seg[sel])
    return arcs


# b's optical axis passes 0.19 (scaled units) from a's: focal from F is well posed (a 1 % error of
# the principal points moves the focal lengths by < 8 %). With target_b=(1, 0, 1) the axes nearly
# meet (0.03) and the same error moves them by 61 %.
WELL_POSED_B = (3.0, 0.0, -3.0)


def pair_scene(n=400, seed=0, target_b=WELL_POSED_B, ka=-0.25, kb=-0.1):
    """Two division-model cameras (1280 x 720, f 900; 1920 x 1080, f 1500) and the exact
    distorted pixels [n x 2] of random points seen by both."""
    rng = np.random.default_rng(seed)
    ia = Intrinsics.centred(1280, 720, 900.0, ka)
    ib = Intrinsics.centred(1920, 1080, 1500.0, kb)
    a = Camera("a", ia, Pose.look_at([0, -20, 5], [0, 0, 0]))
    b = Camera("b", ib, Pose.look_at([15, -12, 8], target_b))
    X = rng.uniform([-8, -8, -2], [8, 8, 6], (4 * n, 3))
    ua, _ = a.project(X)
    ub, _ = b.project(X)
    m = a.in_image(ua) & b.in_image(ub)
    return a, b, ua[m][:n], ub[m][:n]


def webcam_pair(seed):
    """Webcam-like pair: high cameras looking at roughly the same far area (ill-posed for two focals)."""
    rng = np.random.default_rng(seed)
    ia = Intrinsics.centred(1920, 1080, 1500.0, -0.2)
    ib = Intrinsics.centred(1280, 720, 1000.0, -0.1)
    a = Camera("a", ia, Pose.look_at([0, 0, 15], [0, 60, 2]))
    b = Camera("b", ib, Pose.look_at([35, 10, 12], [3, 55, 2]))
    X = np.r_[np.c_[rng.uniform(-40, 40, 3000), rng.uniform(20, 150, 3000), np.zeros(3000)],
              np.c_[rng.uniform(-40, 40, 3000), rng.choice([90, 120, 150], 3000), rng.uniform(0, 25, 3000)]]
    ua, ub = a.project(X)[0], b.project(X)[0]
    m = a.in_image(ua) & b.in_image(ub)
    sel = rng.choice(m.sum(), 500, replace=False)
    return ua[m][sel] + rng.normal(0, 0.7, (500, 2)), ub[m][sel] + rng.normal(0, 0.7, (500, 2))
