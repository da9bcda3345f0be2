"""Synthetic two-camera trajectory data for the sync tests (projected through camera.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from webcam3d.camera import Camera, Intrinsics, Pose


def two_cameras() -> tuple[Camera, Camera]:
    a = Camera("cam0", Intrinsics.centred(1280, 720, 900.0, k=0.0), Pose.look_at([-30, -40, 12], [0, 0, 0]))
    b = Camera("cam1", Intrinsics.centred(1280, 720, 1100.0, k=0.0), Pose.look_at([35, -30, 9], [0, 0, 1]))
    return a, b


def object_paths(n: int, t_lo: float, t_hi: float, rng: np.random.Generator, kind: str = "walk"):
    """n smooth 3D paths X(t) with time span [s, e] inside [t_lo, t_hi] (world clock)."""
    objs = []
    for o in range(n):
        s = rng.uniform(t_lo, t_lo + (t_hi - t_lo) * 0.6)
        e = min(t_hi, s + rng.uniform(8, 25))
        p0 = rng.uniform(-12, 12, 2)
        v = rng.normal(0, 1.5, 2)
        freq = rng.uniform(0.1, 0.5, 2)
        amp = rng.uniform(1, 4, 2)
        phase = rng.uniform(0, 2 * np.pi, 2)
        height = rng.uniform(0.5, 6.0) if kind == "fly" else 0.9

        def X(t, p0=p0, v=v, freq=freq, amp=amp, phase=phase, s=s, height=height):
            tt = t - s
            xy = p0 + np.outer(tt, v) + amp * np.sin(np.outer(tt, freq) * 2 * np.pi / 4 + phase)
            z = height + 0.5 * np.sin(tt * 0.7 + phase[0]) * (height > 1)
            return np.column_stack([xy, np.broadcast_to(z, tt.shape)])

        objs.append((o, s, e, X))
    return objs


def project_tracks(cam: Camera, fps: float, t0: float, n_frames: int, objs, rng, noise_px: float = 0.5,
                   id_offset: int = 0) -> pd.DataFrame:
    """TRACKS table of camera `cam` (frame j at world time t0 + j / fps)."""
    rows = []
    for o, s, e, X in objs:
        j = np.arange(n_frames)
        t = t0 + j / fps
        m = (t >= s) & (t <= e)
        if m.sum() < 2:
            continue
        uv, z = cam.project(X(t[m]))
        ok = cam.in_image(uv) & (z > 0)
        jj, uv = j[m][ok], uv[ok] + rng.normal(0, noise_px, (ok.sum(), 2))
        rows.append(pd.DataFrame({"track_id": o + id_offset, "frame": jj, "x": uv[:, 0], "y": uv[:, 1],
                                  "w": 10.0, "h": 20.0, "score": 1.0}))
    if not rows:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in ("track_id", "frame", "x", "y", "w", "h", "score")})
    return pd.concat(rows, ignore_index=True)


def scene(seed: int = 0, n_common: int = 8, n_extra: int = 3, fps_a: float = 25.0, fps_b: float = 15.0,
          offset_s: float = 37.37, duration: float = 60.0, noise_px: float = 0.5):
    """Two cameras, n_common objects seen by both, n_extra seen by one only.

    Both record `duration` s; camera a starts at world time 0, camera b at -offset_s. Returns (tracks_a, tracks_b,
    fps_a, fps_b, truth) with truth a, b of frame_b = a frame_a + b."""
    rng = np.random.default_rng(seed)
    ca, cb = two_cameras()
    t0_a, t0_b = 0.0, -offset_s
    lo, hi = max(t0_a, t0_b), min(t0_a + duration, t0_b + duration)  # both cameras record
    if hi - lo < 10:
        lo, hi = t0_a, t0_a + duration  # no common time: objects only while a records
    objs = object_paths(n_common + 2 * n_extra, lo, hi, rng)
    only_a = objs[n_common:n_common + n_extra]
    only_b = objs[n_common + n_extra:]
    common = objs[:n_common]
    na = int(duration * fps_a)
    nb = int(duration * fps_b)
    ta = project_tracks(ca, fps_a, t0_a, na, common + only_a, rng, noise_px)
    tb = project_tracks(cb, fps_b, t0_b, nb, common + only_b, rng, noise_px, id_offset=100)
    truth = dict(a=fps_b / fps_a, b=fps_b * (t0_a - t0_b), common=[(o, o + 100) for o, *_ in common])
    return ta, tb, fps_a, fps_b, truth
