"""Small synthetic scenes for the reconstruction tests (built with webcam3d.camera only)."""

from __future__ import annotations

import numpy as np

from webcam3d.camera import Camera, Intrinsics, Pose
from webcam3d.recon.problem import CameraInit, DynamicObs, Problem, StaticObs


def trajectory(obj: int, t: np.ndarray) -> np.ndarray:
    """Smooth 3D path of object obj (metres) at world times t (s)."""
    ph = 1.3 * obj
    return np.column_stack([12 * np.sin(0.15 * t + ph) + 2 * np.sin(0.7 * t), 10 * np.cos(0.12 * t + ph) - 3,
                            1.5 + obj + 0.8 * np.sin(0.5 * t + ph)])


def scene(seed: int = 0, ncam: int = 3, npts: int = 150, nobj: int = 2, duration: float = 30.0,
          noise_px: float = 0.3, fps=(25.0, 30.0, 15.0, 20.0), t0s=(0.0, 0.37, -0.81, 1.1)):
    """Ground-truth cameras, fps and t0 (world time of frame 0), static points, observations.

    Returns (gt, problem_true) where problem_true carries the true intrinsics and sync."""
    rng = np.random.default_rng(seed)
    centres = [(-30, -40, 12), (35, -38, 9), (5, -55, 20), (-45, 10, 15)][:ncam]
    intr = [Intrinsics(1280, 720, 1000, 640, 360, 0.08), Intrinsics(1280, 720, 1150, 640, 360, -0.05),
            Intrinsics(960, 540, 800, 480, 270, 0.12), Intrinsics(1280, 720, 900, 640, 360, 0.0)][:ncam]
    cams = [Camera(f"cam{i}", intr[i], Pose.look_at(centres[i], (0, 0, 1), roll_deg=2.0 * i)) for i in range(ncam)]
    P = np.column_stack([rng.uniform(-25, 25, npts), rng.uniform(-20, 20, npts), rng.uniform(0, 8, npts)])
    ref = 0
    st_pid, st_cam, st_uv = [], [], []
    for i, cam in enumerate(cams):
        uv, _ = cam.project(P)
        ok = cam.in_image(uv, 5)
        st_pid.append(np.flatnonzero(ok))
        st_cam.append(np.full(ok.sum(), i))
        st_uv.append(uv[ok] + rng.normal(0, noise_px, (ok.sum(), 2)))
    dy_o, dy_c, dy_f, dy_uv = [], [], [], []
    for i, cam in enumerate(cams):
        nfr = int(duration * fps[i])
        j = np.arange(nfr)
        tw = t0s[i] + j / fps[i]
        for o in range(nobj):
            uv, _ = cam.project(trajectory(o, tw))
            ok = cam.in_image(uv, 5)
            dy_o.append(np.full(ok.sum(), o))
            dy_c.append(np.full(ok.sum(), i))
            dy_f.append(j[ok].astype(float))
            dy_uv.append(uv[ok] + rng.normal(0, noise_px, (ok.sum(), 2)))
    inits = [CameraInit(c.name, c.intrinsics, fps[i], 1.0 / fps[i], t0s[i] - t0s[ref]) for i, c in enumerate(cams)]
    problem = Problem(inits, ref,
                      StaticObs(np.concatenate(st_pid), np.concatenate(st_cam), np.concatenate(st_uv)),
                      DynamicObs(np.concatenate(dy_o), np.concatenate(dy_c), np.concatenate(dy_f), np.concatenate(dy_uv)))
    gt = {"cameras": cams, "fps": fps[:ncam], "t0": t0s[:ncam], "points": P, "ref": ref}
    return gt, problem


def perturbed(problem: Problem, seed: int = 1, f_rel=0.05, dk=0.05, dbeta=0.05, dalpha_rel=2e-4) -> Problem:
    rng = np.random.default_rng(seed)
    cams = []
    for i, c in enumerate(problem.cams):
        I = c.intrinsics
        f = I.f * (1 + rng.choice([-1, 1]) * f_rel)
        k = I.k + rng.choice([-1, 1]) * dk
        a, b = c.alpha, c.beta
        if i != problem.ref:
            a *= 1 + rng.choice([-1, 1]) * dalpha_rel
            b += rng.choice([-1, 1]) * dbeta
        cams.append(CameraInit(c.name, Intrinsics(I.width, I.height, f, I.cx, I.cy, k), c.fps, a, b))
    return Problem(cams, problem.ref, problem.static, problem.dynamic)
