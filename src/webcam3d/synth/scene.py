"""Static piecewise-planar scene: ray casting, view-consistent procedural textures, sky,
clouds and haze, rendered per pixel through exact division-model cameras.

Textures are functions of the surface point (metres along the surface), so two cameras see
the same texture at the same 3D point. Anti-aliasing: every texture octave / pattern is
faded out where it is finer than the pixel footprint (a prefilter), and the image is
supersampled (ss x ss rays per pixel, averaged).
"""

from __future__ import annotations

import numpy as np
import cv2

from webcam3d.camera import Camera
from webcam3d.synth.spec import SkySpec, Surface

Array = np.ndarray
TILE = 256
OCTAVES = 7
_REMAP_COLS = 4096


def _hash(*ints: Array) -> Array:
    """Deterministic hash of integer arrays -> uniform floats in [0, 1)."""
    h = np.uint32(2166136261)
    out = np.full(np.broadcast(*ints).shape, h, dtype=np.uint32)
    for v in ints:
        x = np.asarray(v).astype(np.int64).astype(np.uint32)
        out = (out ^ x) * np.uint32(16777619)
        out ^= out >> np.uint32(13)
        out = out * np.uint32(0x5BD1E995)
        out ^= out >> np.uint32(15)
    return out.astype(np.float64) / 2.0**32


def noise_tiles(rng: np.random.Generator, n: int = OCTAVES) -> list[Array]:
    """n periodic band-limited noise tiles [TILE x TILE] float32, zero mean, unit std."""
    fy = np.fft.fftfreq(TILE)[:, None]
    fx = np.fft.fftfreq(TILE)[None, :]
    sigma = 1.2  # px of the tile
    filt = np.exp(-2 * (np.pi * sigma) ** 2 * (fx**2 + fy**2))
    tiles = []
    for _ in range(n):
        w = rng.standard_normal((TILE, TILE))
        t = np.real(np.fft.ifft2(np.fft.fft2(w) * filt))
        t = (t - t.mean()) / t.std()
        tiles.append(t.astype(np.float32))
    return tiles


def sample_tile(tile: Array, x: Array, y: Array) -> Array:
    """Bilinear, wrap-around lookup of tile at tile-pixel coordinates x, y [N]."""
    n = len(x)
    if n == 0:
        return np.zeros(0, np.float32)
    rows = -(-n // _REMAP_COLS)
    mx = np.zeros(rows * _REMAP_COLS, np.float32)
    my = np.zeros(rows * _REMAP_COLS, np.float32)
    mx[:n] = np.mod(x, TILE)
    my[:n] = np.mod(y, TILE)
    out = cv2.remap(
        tile,
        mx.reshape(rows, _REMAP_COLS),
        my.reshape(rows, _REMAP_COLS),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_WRAP,
    )
    return out.ravel()[:n]


def _box_cov(half: float | Array, d: Array, phi: Array) -> Array:
    """Coverage (0..1) of the interval |d| < half, box-filtered with width phi."""
    return np.clip((half - np.abs(d)) / phi + 0.5, 0.0, 1.0)


class StaticScene:
    """Ray caster and shader for a tuple of Surfaces plus sky (world frame, metres)."""

    def __init__(self, surfaces: tuple[Surface, ...], sky: SkySpec, rng: np.random.Generator):
        self.surfaces = surfaces
        self.sky = sky
        o = np.array([s.origin for s in surfaces], float)
        eu = np.array([s.edge_u for s in surfaces], float)
        ev = np.array([s.edge_v for s in surfaces], float)
        self.O = o
        self.lu = np.linalg.norm(eu, axis=1)
        self.lv = np.linalg.norm(ev, axis=1)
        self.U = eu / self.lu[:, None]
        # v axis orthogonalised against u (edges are meant to be orthogonal)
        v = ev - np.sum(ev * self.U, axis=1, keepdims=True) * self.U
        self.V = v / np.linalg.norm(v, axis=1, keepdims=True)
        self.N = np.cross(self.U, self.V)
        self.tiles = noise_tiles(rng)
        self.offsets = rng.uniform(0, TILE, (len(surfaces) + 1, OCTAVES, 2))
        self.angles = rng.uniform(0, np.pi, OCTAVES)
        self.sun = np.asarray(sky.sun, float) / np.linalg.norm(sky.sun)
        self.is_water = np.array([s.material == "water" for s in surfaces])

    # ------------------------------------------------------------ geometry
    def intersect(self, C: Array, D: Array, surfaces=None) -> tuple[Array, Array]:
        """Nearest hit of rays C + t D (C [3] or [N x 3], D [N x 3] unit, world).

        Returns (t [N] distance, inf where none; index [N] of the surface, -1 where none)."""
        D = np.asarray(D, float)
        C = np.asarray(C, float)
        t_best = np.full(len(D), np.inf)
        idx = np.full(len(D), -1, np.int32)
        for i in range(len(self.surfaces)) if surfaces is None else surfaces:
            self._intersect_one(int(i), C, D, t_best, idx)
        return t_best, idx

    def _intersect_one(self, i: int, C: Array, D: Array, t_best: Array, idx: Array) -> None:
        """Update (t_best, idx) in place with surface i."""
        denom = D @ self.N[i]
        num = (self.O[i] - C) @ self.N[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / denom
        ok = (t > 1e-6) & (t < t_best)
        sub = np.flatnonzero(ok)
        if not len(sub):
            return
        ts = t[sub]
        P = (C if C.ndim == 1 else C[sub]) + ts[:, None] * D[sub]
        rel = P - self.O[i]
        s = rel @ self.U[i]
        q = rel @ self.V[i]
        inside = (s >= 0) & (s <= self.lu[i]) & (q >= 0) & (q <= self.lv[i])
        sel = sub[inside]
        t_best[sel] = ts[inside]
        idx[sel] = i

    def screen_boxes(self, cam: Camera, n_edge: int = 24, margin: float = 4.0) -> list[tuple[int, int, int, int] | None]:
        """Pixel box (x0, y0, x1, y1) that contains the image of each surface, None where the
        surface reaches behind the camera (then every ray must be tested)."""
        W, H = cam.intrinsics.width, cam.intrinsics.height
        a = np.linspace(0, 1, n_edge)
        z0, o1 = np.zeros_like(a), np.ones_like(a)
        ab = np.concatenate([np.stack(p, 1) for p in ((a, z0), (o1, a), (a, o1), (z0, a))])
        out = []
        for i in range(len(self.surfaces)):
            pts = self.O[i] + ab[:, :1] * self.U[i] * self.lu[i] + ab[:, 1:] * self.V[i] * self.lv[i]
            uv, z = cam.project(pts)
            if (z <= 1e-3).any() or not np.isfinite(uv).all():
                out.append(None)
                continue
            x0, y0 = np.floor(uv.min(0) - margin).astype(int)
            x1, y1 = np.ceil(uv.max(0) + margin).astype(int)
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
            out.append((x0, y0, x1, y1) if (x1 > x0 and y1 > y0) else (0, 0, 0, 0))
        return out

    # ------------------------------------------------------------ textures
    def fbm(self, key: int, s: Array, q: Array, phi: Array, scale: float) -> Array:
        """Multi-scale noise (about unit std at full detail) at surface coordinates (m).

        Octave o has wavelength scale / 2^o and fades out where it is finer than ~4 px
        footprints (phi: metres per pixel at the sample)."""
        total = np.zeros(len(s))
        norm = 0.0
        for o in range(OCTAVES):
            lam = scale / 2.0**o
            w = np.clip(lam / (3.0 * phi) - 1.0, 0.0, 1.0)
            amp = 0.72**o
            norm += amp**2
            live = w > 0
            if not live.any():
                continue
            a = self.angles[o]
            ca, sa = np.cos(a), np.sin(a)
            ss, qq = s[live], q[live]
            x = (ca * ss - sa * qq) * (4.0 / lam) + self.offsets[key, o, 0]
            y = (sa * ss + ca * qq) * (4.0 / lam) + self.offsets[key, o, 1]
            total[live] += amp * w[live] * sample_tile(self.tiles[o], x, y)
        return total / np.sqrt(norm)

    def albedo(self, i: int, s: Array, q: Array, phi: Array) -> Array:
        """Surface colour [N x 3] (0..1) of surface i at texture coordinates (m)."""
        sf = self.surfaces[i]
        rgb = np.asarray(sf.rgb, float)
        m = sf.material
        noise = self.fbm(i, s, q, phi, sf.noise_scale)
        bright = 1.0 + sf.contrast * noise
        if m in ("paving", "concrete"):
            cu, cv = sf.cell
            iu, iv = np.floor(s / cu), np.floor(q / cv)
            if m == "concrete":  # running bond
                iu = np.floor(s / cu + 0.5 * (iv % 2))
            lod = np.clip(min(cu, cv) / (3.0 * phi) - 1.0, 0.0, 1.0)
            h = _hash(iu, iv, np.full_like(iu, i))
            cellb = 1.0 + sf.jitter * (2.0 * h - 1.0)
            du = np.abs(np.mod(s / cu + (0.5 * (iv % 2) if m == "concrete" else 0.0), 1.0) - 0.5) * cu
            dv = np.abs(np.mod(q / cv, 1.0) - 0.5) * cv
            g = 0.04 if m == "paving" else 0.03
            grout = np.maximum(1 - _box_cov(cu / 2 - g, du, phi), 1 - _box_cov(cv / 2 - g, dv, phi))
            mean_grout = 1 - (1 - 2 * g / cu) * (1 - 2 * g / cv)
            grout = lod * grout + (1 - lod) * mean_grout
            bright = bright * (1 + lod * (cellb - 1)) * (1 - 0.45 * grout)
            return np.clip(bright, 0, 3)[:, None] * rgb
        if m in ("facade", "billboard"):
            sx, sz = sf.cell
            ww, wh = sf.window
            iu, iv = np.floor(s / sx), np.floor(q / sz)
            fu = s - (iu + 0.5) * sx
            fv = q - (iv + 0.5) * sz
            lod = np.clip(min(ww, wh) / (2.0 * phi) - 1.0, 0.0, 1.0)
            cov = _box_cov(ww / 2, fu, phi) * _box_cov(wh / 2, fv, phi)
            # windows only where the whole cell lies on the facade
            nu = np.floor(self.lu[i] / sx)
            nv = np.floor(self.lv[i] / sz)
            full = (iu >= 0) & (iu < nu) & (iv >= 0) & (iv < nv)
            cov = cov * full
            h = _hash(iu, iv, np.full_like(iu, i + 7))
            if m == "billboard":
                # saturated panels of random hue with their own noise: signs, screens
                hh = _hash(iu, iv, np.full_like(iu, i + 11))
                hue = (hh * 180).astype(np.uint8)
                hsv = np.stack([hue, np.full_like(hue, 200), (120 + 120 * h).astype(np.uint8)], 1)[None]
                glass = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0].astype(float) / 255.0
                glass *= (1.0 + 0.5 * sf.contrast * self.fbm(len(self.surfaces), s, q, phi, 1.0))[:, None]
            else:
                wr = np.asarray(sf.window_rgb, float)
                gb = 1.0 + sf.jitter * (2.0 * h - 1.0)
                lit = (_hash(iu, iv, np.full_like(iu, i + 3)) < 0.12 * sf.jitter).astype(float)
                glass = wr[None] * gb[:, None] * (1 - lit[:, None]) + lit[:, None] * np.array([0.95, 0.85, 0.55])
            # floor slab line at the bottom of each storey (facades only)
            if m == "facade":
                slab = 1 - _box_cov(0.15, np.mod(q, sz), phi) * np.clip(0.3 / (3 * phi) - 0.2, 0, 1)
                bright = bright * (0.75 + 0.25 * slab)
            wall = np.clip(bright, 0, 3)[:, None] * rgb
            fill = ww * wh / (sx * sz)
            mean_glass = glass.mean(0, keepdims=True) if len(glass) else glass
            c_lod = wall * (1 - cov[:, None]) + glass * cov[:, None]
            c_far = wall * (1 - fill * full[:, None]) + mean_glass * fill * full[:, None]
            return lod[:, None] * c_lod + (1 - lod[:, None]) * c_far
        return np.clip(bright, 0, 3)[:, None] * rgb

    def sky_colour(self, C: Array, D: Array, footprint: Array) -> tuple[Array, Array]:
        """Sky with a cloud layer at sky.cloud_height, hazed by distance. Returns (rgb, t_cloud)."""
        sk = self.sky
        dz = D[:, 2]
        e = np.clip(dz, 0.0, 1.0)
        g = np.clip(e / 0.45, 0, 1) ** 0.6
        col = (1 - g)[:, None] * np.asarray(sk.horizon_rgb) + g[:, None] * np.asarray(sk.zenith_rgb)
        t_cloud = np.full(len(D), np.inf)
        up = dz > 1e-4
        if sk.cloud_cover > 0 and up.any():
            Cz = C[2] if C.ndim == 1 else C[up, 2]
            t = (sk.cloud_height - Cz) / dz[up]
            P = (C if C.ndim == 1 else C[up]) + t[:, None] * D[up]
            phi = footprint[up] * t / np.maximum(dz[up], 0.05)
            n = self.fbm(len(self.surfaces), P[:, 0], P[:, 1], phi, sk.cloud_scale)
            # threshold for the requested cover (noise ~ N(0, 1) at full detail)
            thr = -1.0 * np.tan((sk.cloud_cover - 0.5) * 2.9)
            dens = np.clip((n - thr) * 1.6, 0, 1) ** 1.2
            shade = 0.85 + 0.15 * np.clip(n - thr, 0, 1)
            cc = np.asarray(sk.cloud_rgb) * shade[:, None]
            a = np.exp(-t / sk.haze_distance)[:, None]
            cc = cc * a + np.asarray(sk.haze_rgb) * (1 - a)
            col[up] = col[up] * (1 - dens[:, None]) + cc * dens[:, None]
            t_cloud[up] = t
        return col, t_cloud

    def shade(self, C: Array, D: Array, t: Array, idx: Array, pix_angle: float | Array) -> Array:
        """Colour [N x 3] (0..1) seen along rays with hits (t, idx) from intersect()."""
        col = np.zeros((len(D), 3))
        sk = self.sky
        hit = idx >= 0
        pa = np.broadcast_to(np.asarray(pix_angle, float), (len(D),))
        for i in np.unique(idx[hit]):
            sel = np.flatnonzero(idx == i)
            P = (C if C.ndim == 1 else C[sel]) + t[sel, None] * D[sel]
            rel = P - self.O[i]
            s, q = rel @ self.U[i], rel @ self.V[i]
            cosi = np.abs(D[sel] @ self.N[i])
            phi = t[sel] * pa[sel] / np.maximum(cosi, 0.1)
            alb = self.albedo(int(i), s, q, phi)
            nrm = self.N[i] * np.where(D[sel] @ self.N[i] > 0, -1.0, 1.0)[:, None]
            lam = np.clip(nrm @ self.sun, 0, 1)
            col[sel] = alb * (sk.ambient + (1 - sk.ambient) * lam)[:, None]
        a = np.exp(-np.where(hit, t, 0) / sk.haze_distance)[:, None]
        col = col * a + np.asarray(sk.haze_rgb) * (1 - a)
        if (~hit).any():
            miss = np.flatnonzero(~hit)
            sc, _ = self.sky_colour(C if C.ndim == 1 else C[miss], D[miss], pa[miss])
            col[miss] = sc
        return col


def sample_grid(x0: int, y0: int, x1: int, y1: int, ss: int) -> Array:
    """Sub-pixel sample positions [(y1-y0)*ss x (x1-x0)*ss x 2] (u, v) in COLMAP pixels
    (pixel (0, 0) covers [0, 1]^2) for the pixel block [y0, y1) x [x0, x1)."""
    u = x0 + (np.arange((x1 - x0) * ss) + 0.5) / ss
    v = y0 + (np.arange((y1 - y0) * ss) + 0.5) / ss
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu, vv], -1)


def world_rays(cam: Camera, uv: Array) -> Array:
    """Unit world-frame ray directions [N x 3] for distorted pixels uv [N x 2]."""
    return cam.intrinsics.rays(uv) @ cam.pose.R


def render_static(scene: StaticScene, cam: Camera, ss: int, rows_per_chunk: int = 32) -> tuple[Array, Array, Array]:
    """Object-free, noise-free render of one camera.

    Returns (image [H x W x 3] float32 RGB 0..1; depth [H*ss x W*ss] float32: distance (m)
    along each sub-pixel ray to the static scene, inf for sky; rays [H*ss x W*ss x 3]
    float32 unit world directions of the sub-pixel samples)."""
    W, H = cam.intrinsics.width, cam.intrinsics.height
    C = cam.pose.centre
    img = np.zeros((H, W, 3), np.float32)
    depth = np.zeros((H * ss, W * ss), np.float32)
    rays = np.zeros((H * ss, W * ss, 3), np.float32)
    pix_angle = 1.0 / cam.intrinsics.f
    boxes = scene.screen_boxes(cam)
    for y0 in range(0, H, rows_per_chunk):
        y1 = min(H, y0 + rows_per_chunk)
        uv = sample_grid(0, y0, W, y1, ss)
        shp = uv.shape[:2]
        D = world_rays(cam, uv.reshape(-1, 2))
        t = np.full(len(D), np.inf)
        idx = np.full(len(D), -1, np.int32)
        D2, t2, i2 = D.reshape(shp + (3,)), t.reshape(shp), idx.reshape(shp)
        for i, bb in enumerate(boxes):
            if bb is None:
                scene._intersect_one(i, C, D, t, idx)
                continue
            bx0, by0, bx1, by1 = bb
            if by1 <= y0 or by0 >= y1 or bx1 <= bx0:
                continue
            r0, r1 = (max(by0, y0) - y0) * ss, (min(by1, y1) - y0) * ss
            sub_t = t2[r0:r1, bx0 * ss : bx1 * ss].copy()
            sub_i = i2[r0:r1, bx0 * ss : bx1 * ss].copy()
            st, si = sub_t.reshape(-1), sub_i.reshape(-1)
            scene._intersect_one(i, C, D2[r0:r1, bx0 * ss : bx1 * ss].reshape(-1, 3), st, si)
            t2[r0:r1, bx0 * ss : bx1 * ss] = st.reshape(sub_t.shape)
            i2[r0:r1, bx0 * ss : bx1 * ss] = si.reshape(sub_i.shape)
        col = scene.shade(C, D, t, idx, pix_angle)
        col = col.reshape(y1 - y0, ss, W, ss, 3).mean(axis=(1, 3))
        img[y0:y1] = col
        depth[y0 * ss : y1 * ss] = t.reshape(shp)
        rays[y0 * ss : y1 * ss] = D2
    return img, depth, rays
