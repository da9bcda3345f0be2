"""Per-frame rendering of moving objects over the static render of one camera.

Objects are ray-cast only inside their projected bounding boxes, at the same sub-pixel
samples as the static render (rays precomputed per camera), depth-tested against the static
depth map and against each other (nearest hit per sample), and blended by coverage into the
static image. All objects of a frame are cast in one vectorised pass."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from webcam3d.camera import Camera
from webcam3d.synth.objects import SHAPES, Objects
from webcam3d.synth.scene import StaticScene, sample_grid, world_rays

Array = np.ndarray

_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
KIND_ORDER = tuple(SHAPES)
VIS_COLUMNS = ("object_id", "x", "y", "x0", "y0", "x1", "y1", "visible_fraction", "pixels")


def intersect_kind(kind: str, o: Array, d: Array, t_min: Array | float = 0.0) -> tuple[Array, Array, Array]:
    """Rays o + t d, t > t_min, against the size-1 shape of `kind` (object frame scaled by
    1/size).

    o, d: [N x 3] (d unit). Returns (t [N], inf where missed; normal [N x 3] object frame;
    primitive index [N] that was hit, -1 where missed)."""
    n = len(d)
    dt = d.dtype
    t_best = np.full(n, np.inf, dt)
    nrm = np.zeros((n, 3), dt)
    prim = np.full(n, -1, np.int8)
    inv = None
    for j, (tp, c, h, _) in enumerate(SHAPES[kind]):
        c = np.asarray(c, dt)
        h = np.asarray(h, dt)
        oc = o - c
        if tp == "ell":
            os_, ds = oc / h, d / h
            a = np.einsum("ij,ij->i", ds, ds)
            b = 2 * np.einsum("ij,ij->i", ds, os_)
            cc = np.einsum("ij,ij->i", os_, os_) - 1.0
            disc = b * b - 4 * a * cc
            ok = disc >= 0
            t = (-b - np.sqrt(np.where(ok, disc, 0))) / (2 * a)  # nearest root
            better = np.flatnonzero(ok & (t > t_min) & (t < t_best))
            if len(better):
                p = oc[better] + t[better, None] * d[better]
                nn = p / h**2
                nrm[better] = nn / np.linalg.norm(nn, axis=1, keepdims=True)
        else:
            if inv is None:
                with np.errstate(divide="ignore"):
                    inv = 1.0 / d
            with np.errstate(invalid="ignore"):
                t1 = (-h - oc) * inv
                t2 = (h - oc) * inv
            tmin = np.fmin(t1, t2)
            tn = tmin.max(axis=1)
            tf = np.fmax(t1, t2).min(axis=1)
            t = tn
            better = np.flatnonzero((tn <= tf) & (tn > t_min) & (tn < t_best))
            if len(better):
                ax = tmin[better].argmax(axis=1)
                k = np.arange(len(ax))
                nn = np.zeros((len(ax), 3), dt)
                nn[k, ax] = -np.sign(d[better, ax])
                nrm[better] = nn
        t_best[better] = t[better]
        prim[better] = j
    return t_best, nrm, prim


class CameraRenderer:
    """Renders frames of one camera: static image + objects at world time t.

    Objects whose box is at most `small_px` pixels are cast at the ss x ss sub-pixel samples
    (anti-aliased); larger ones with one ray per pixel centre, replicated to the sub-pixel
    samples for the depth test and compositing."""

    def __init__(self, cam: Camera, scene: StaticScene, objects: Objects, ss: int, static_rgb: Array, static_depth: Array, rays: Array, small_px: int = 300):
        self.cam = cam
        self.scene = scene
        self.objects = objects
        self.ss = ss
        self.small_px = small_px
        self.W, self.H = cam.intrinsics.width, cam.intrinsics.height
        self.C = cam.pose.centre
        self.static_bgr = np.ascontiguousarray(static_rgb[..., ::-1], dtype=np.float32)
        self.static_flat = self.static_bgr.reshape(-1, 3)
        self.static_u8 = to_u8(self.static_bgr)
        self.depth_flat = static_depth.reshape(-1)
        self.rays_flat = rays.reshape(-1, 3)
        uv = sample_grid(0, 0, self.W, self.H, 1).reshape(-1, 2)
        self.centre_rays = world_rays(cam, uv).astype(np.float32)
        self.half = np.array([objects.half_extent(i) for i in range(len(objects))]).reshape(-1, 3)
        self.colours = np.zeros((len(objects), max(len(v) for v in SHAPES.values()), 3))
        for i in range(len(objects)):
            for j, (_, _, _, role) in enumerate(SHAPES[objects.kind[i]]):
                self.colours[i, j] = objects.colours[i][role]
        self.kind_id = np.array([KIND_ORDER.index(k) for k in objects.kind], np.int64)
        self.emissive = np.array([k == "marker" for k in objects.kind], bool)
        self.buf = np.full(self.depth_flat.shape, -1, np.int64)  # per sub-pixel sample
        self.pbuf = np.full(self.W * self.H, -1, np.int64)  # per pixel
        self.tpix = np.full(self.W * self.H, np.inf)
        self.cnt = np.zeros(self.W * self.H, np.int64)
        self.S = ss * ss  # sub-pixel samples per pixel
        self.sub = np.array([a * self.W * ss + b for a in range(ss) for b in range(ss)], np.int64)  # [S]
        self.sun = scene.sun
        self.sky = scene.sky

    def boxes(self, P: Array, R: Array, half: Array) -> Array:
        """Pixel blocks [n x 4] (x0, y0, x1, y1) covering the objects' boxes; all zero where
        an object is out of view or reaches behind the camera."""
        corners = P[:, None, :] + np.einsum("kj,nij->nki", _CORNERS, R * half[:, None, :])
        uv, z = self.cam.project(corners.reshape(-1, 3))
        uv = uv.reshape(-1, 8, 2)
        z = z.reshape(-1, 8)
        ok = (z > 0.05).all(1) & np.isfinite(uv).all((1, 2))
        uv = np.where(ok[:, None, None], uv, 0.0)
        # 1 px margin plus 3% of the size for the curvature of projected edges
        span = uv.max(1) - uv.min(1)
        lo = np.floor(uv.min(1) - 1 - 0.03 * span).astype(np.int64)
        hi = np.ceil(uv.max(1) + 1 + 0.03 * span).astype(np.int64)
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, [self.W, self.H])
        ok &= (hi > lo).all(1) & ((hi - lo).prod(1) < self.W * self.H)
        out = np.concatenate([lo, hi], 1)
        out[~ok] = 0
        return out

    def render(self, t: float, owner: Array | None = None) -> tuple[Array, dict[str, Array]]:
        """Noise-free frame at world time t: (BGR uint8 [H x W x 3], records of the objects
        drawn, as arrays keyed by VIS_COLUMNS). If `owner` ([H*ss x W*ss] int array) is
        given, it is filled with the id of the object seen at each sub-pixel sample (-1: none)."""
        if owner is not None:
            owner[:] = -1
        ob = self.objects
        out = self.static_u8.copy()
        if not len(ob):
            return out, _no_records()
        alive = np.flatnonzero((ob.t_in <= t) & (t <= ob.t_out))
        if not len(alive):
            return out, _no_records()
        alive = alive[np.argsort(self.kind_id[alive], kind="stable")]
        P = ob.position(t, alive)
        R = ob.rotation(t, alive)
        bb = self.boxes(P, R, self.half[alive])
        keep = np.flatnonzero(bb[:, 2] > bb[:, 0])
        if not len(keep):
            return out, _no_records()
        key, lobj, isbig, o, d = self._object_rays(alive, keep, bb, P, R)
        gid = alive[lobj]
        t_obj, nrm, prim = self._cast(o, d, gid)
        hit = np.flatnonzero(np.isfinite(t_obj))
        hb, hs = hit[isbig[hit]], hit[~isbig[hit]]
        n = len(alive)
        n_alone = np.bincount(lobj[hs], minlength=n) + self.S * np.bincount(lobj[hb], minlength=n)
        ws = self._nearest_small(hs, key, t_obj)
        wb, wbn, wbp = self._nearest_big(hb, key, t_obj)
        ws, wbw, win, wpix, wwt = self._merge(ws, wb, wbn, wbp, key, t_obj)
        c = self._shade(R[lobj[win]], nrm[win], gid[win], prim[win], t_obj[win], wwt)
        self._composite(out, c, wpix, wwt)
        if owner is not None:
            self._fill_owner(owner, key, gid, ws, wb, wbw)
        return out, self._records(alive, P, lobj[win], wpix, wwt, n_alone)

    def _box_samples(self, x0: int, y0: int, x1: int, y1: int) -> tuple[Array, Array, bool]:
        """Samples cast for one object box: (sub-pixel sample index [m], world ray [m x 3],
        small). A small box casts every sub-pixel sample; a big one casts one ray per pixel
        centre, indexed by the pixel's first sub-pixel sample."""
        ss = self.ss
        Wss = self.W * ss
        small = (x1 - x0) * (y1 - y0) <= self.small_px
        if small:
            rows, cols = np.arange(y0 * ss, y1 * ss), np.arange(x0 * ss, x1 * ss)
            key = (rows[:, None] * Wss + cols[None, :]).ravel()
            D = self.rays_flat[key]
        else:
            rows, cols = np.arange(y0, y1), np.arange(x0, x1)
            pixk = (rows[:, None] * self.W + cols[None, :]).ravel()
            D = self.centre_rays[pixk]
            key = (rows[:, None] * ss * Wss + cols[None, :] * ss).ravel()  # first sub-sample
        return key, D, small

    def _object_rays(self, alive: Array, keep: Array, bb: Array, P: Array, R: Array) -> tuple[Array, Array, Array, Array, Array]:
        """Rays of the objects `keep` (indices into `alive`), contiguous per object, in object
        frames scaled by 1/size: (sample index, object index into alive, big, origin, direction)."""
        keys, objs, big, o_l, d_l = [], [], [], [], []
        for k in keep:
            x0, y0, x1, y1 = bb[k]
            key, D, small = self._box_samples(x0, y0, x1, y1)
            size = self.objects.size[alive[k]]
            keys.append(key)
            objs.append(np.full(len(key), k, np.int64))
            big.append(np.full(len(key), not small))
            d_l.append(D.astype(float) @ R[k])
            o_l.append(np.broadcast_to((self.C - P[k]) @ R[k] / size, (len(key), 3)))
        return np.concatenate(keys), np.concatenate(objs), np.concatenate(big), np.concatenate(o_l), np.concatenate(d_l)

    def _cast(self, o: Array, d: Array, gid: Array) -> tuple[Array, Array, Array]:
        """Intersect the rays (sorted by kind) with their objects: (world distance t [m], inf
        where missed; normal [m x 3] object frame; primitive index [m], -1 where missed)."""
        t_obj = np.full(len(gid), np.inf)
        nrm = np.zeros((len(gid), 3))
        prim = np.full(len(gid), -1, np.int8)
        kid = self.kind_id[gid]
        bounds = np.flatnonzero(np.r_[True, kid[1:] != kid[:-1], True])
        for a, b in zip(bounds[:-1], bounds[1:]):
            tk, nrm[a:b], prim[a:b] = _cast_kind(KIND_ORDER[kid[a]], o[a:b], d[a:b])
            t_obj[a:b] = tk * self.objects.size[gid[a:b]]
        return t_obj, nrm, prim

    def _pixel(self, key: Array) -> Array:
        """Pixel index (row-major, W per row) of sub-pixel sample indices."""
        Wss = self.W * self.ss
        return (key // Wss // self.ss) * self.W + (key % Wss) // self.ss

    def _nearest_small(self, hs: Array, key: Array, t_obj: Array) -> Array:
        """Hits of small objects in front of the static depth at their sub-pixel sample and
        nearest of all small hits there (written far to near, the last write wins)."""
        vs = hs[t_obj[hs] < self.depth_flat[key[hs]]]
        order = vs[np.argsort(-t_obj[vs], kind="stable")]
        self.buf[key[order]] = order
        ws = vs[self.buf[key[vs]] == vs]
        self.buf[key[vs]] = -1
        return ws

    def _nearest_big(self, hb: Array, key: Array, t_obj: Array) -> tuple[Array, Array, Array]:
        """Hits of big objects (one ray per pixel) depth-tested against the pixel's S static
        samples, nearest of all big hits per pixel: (hit, samples in front [1..S], pixel)."""
        kb = key[hb]
        nvb = (t_obj[hb][:, None] < self.depth_flat[kb[:, None] + self.sub[None, :]]).sum(1)
        sel = nvb > 0
        vb, nvb = hb[sel], nvb[sel]
        pb = self._pixel(key[vb])
        order = np.argsort(-t_obj[vb], kind="stable")
        self.pbuf[pb[order]] = order
        wm = self.pbuf[pb] == np.arange(len(vb))
        self.pbuf[pb] = -1
        return vb[wm], nvb[wm], pb[wm]

    def _merge(self, ws: Array, wb: Array, wbn: Array, wbp: Array, key: Array, t_obj: Array) -> tuple[Array, Array, Array, Array, Array]:
        """Small samples in front of a big object's pixel take their share of it; small
        samples behind it drop out. Returns (small winners, big winners' weights, and every
        drawn hit with its pixel and weight in sub-pixel samples)."""
        ps = self._pixel(key[ws])
        self.tpix[wbp] = t_obj[wb]
        keep = t_obj[ws] < self.tpix[ps]
        self.tpix[wbp] = np.inf
        ws, ps = ws[keep], ps[keep]
        np.add.at(self.cnt, ps, 1)
        wbw = np.maximum(0, np.minimum(wbn, self.S - self.cnt[wbp]))
        self.cnt[ps] = 0
        win = np.concatenate([ws, wb])
        wpix = np.concatenate([ps, wbp])
        wwt = np.concatenate([np.ones(len(ws), np.int64), wbw])
        sel = wwt > 0
        return ws, wbw, win[sel], wpix[sel], wwt[sel]

    def _shade(self, R: Array, nrm: Array, gid: Array, prim: Array, t: Array, wwt: Array) -> Array:
        """BGR colour [m x 3] of drawn hits times their weight: albedo * (ambient + diffuse),
        hazed by distance. R: the objects' rotations; nrm: object-frame normals; gid: object
        ids; prim: primitive hit; t: distance (m)."""
        nw = np.einsum("nij,nj->ni", R, nrm)
        lam = np.clip(nw @ self.sun, 0, 1)
        amb = self.sky.ambient
        shade = np.where(self.emissive[gid], 1.0, amb + (1 - amb) * lam)
        c = self.colours[gid, prim] * shade[:, None]
        a = np.exp(-t / self.sky.haze_distance)[:, None]
        return (c * a + np.asarray(self.sky.haze_rgb) * (1 - a))[:, ::-1] * wwt[:, None]  # BGR

    def _composite(self, out: Array, c: Array, wpix: Array, wwt: Array) -> None:
        """Blend the weighted colours into `out` by coverage: each pixel keeps the static
        image for the share of its S samples no object covers."""
        upix, inv = np.unique(wpix, return_inverse=True)
        acc = np.stack([np.bincount(inv, weights=c[:, ch], minlength=len(upix)) for ch in range(3)], 1)
        cnt = np.bincount(inv, weights=wwt, minlength=len(upix))
        newc = self.static_flat[upix] * (1 - cnt / self.S)[:, None] + acc / self.S
        out.reshape(-1, 3)[upix] = to_u8(newc)

    def _fill_owner(self, owner: Array, key: Array, gid: Array, ws: Array, wb: Array, wbw: Array) -> None:
        """Write the object id seen at each drawn sub-pixel sample into `owner`."""
        of = owner.reshape(-1)
        of[key[ws]] = gid[ws]
        big_w = wb[wbw > 0]
        of[(key[big_w][:, None] + self.sub[None, :]).ravel()] = np.repeat(gid[big_w], self.S)

    def _records(self, alive: Array, P: Array, lw: Array, wpix: Array, wwt: Array, n_alone: Array) -> dict[str, Array]:
        """Per-object records (VIS_COLUMNS) of the objects with any hit, by object id:
        projected centre, visible mask bbox (pixel edges), visible fraction, pixels.
        lw: object index (into alive) of each drawn hit; n_alone: samples hit per object
        without occlusion."""
        n = len(alive)
        n_vis = np.bincount(lw, weights=wwt, minlength=n)
        drawn = np.flatnonzero(n_alone > 0)
        x0, y0, x1, y1 = _mask_boxes(lw, wpix % self.W, wpix // self.W, n)
        uvc, _ = self.cam.project(P[drawn])
        order = np.argsort(alive[drawn])
        drawn = drawn[order]
        uvc = uvc[order]
        return {
            "object_id": alive[drawn].astype(np.int64),
            "x": uvc[:, 0],
            "y": uvc[:, 1],
            "x0": x0[drawn],
            "y0": y0[drawn],
            "x1": x1[drawn],
            "y1": y1[drawn],
            "visible_fraction": n_vis[drawn] / n_alone[drawn],
            "pixels": n_vis[drawn] / self.S,
        }


def _no_records() -> dict[str, Array]:
    """Empty per-object records (no object drawn)."""
    return {k: np.zeros(0, np.int64 if k == "object_id" else float) for k in VIS_COLUMNS}


def _cast_kind(kind: str, o: Array, d: Array) -> tuple[Array, Array, Array]:
    """Rays o + t d (object frame scaled by 1/size, float64) against the size-1 shape of
    `kind`: (t [m], inf where missed; normal [m x 3]; primitive index [m]). The origins move
    to the point of each ray nearest the object (float64) and the short remaining problem is
    cast in float32, without cancellation."""
    s0 = -np.einsum("ij,ij->i", o, d)
    near = (o + s0[:, None] * d).astype(np.float32)
    tk, nk, pk = intersect_kind(kind, near, d.astype(np.float32), (-s0).astype(np.float32))
    return tk + s0, nk, pk


def _mask_boxes(lw: Array, px: Array, py: Array, n: int) -> tuple[Array, Array, Array, Array]:
    """Bounding boxes (x0, y0, x1, y1 [n], pixel edges; NaN where none) of the pixels px, py
    drawn for each object index lw in [0, n)."""
    x0 = np.full(n, np.nan)
    y0, x1, y1 = x0.copy(), x0.copy(), x0.copy()
    if len(lw):
        so = np.argsort(lw, kind="stable")
        lws = lw[so]
        starts = np.flatnonzero(np.r_[True, lws[1:] != lws[:-1]])
        ids = lws[starts]
        x0[ids] = np.minimum.reduceat(px[so], starts)
        x1[ids] = np.maximum.reduceat(px[so], starts) + 1
        y0[ids] = np.minimum.reduceat(py[so], starts)
        y1[ids] = np.maximum.reduceat(py[so], starts) + 1
    return x0, y0, x1, y1


def to_u8(img: Array) -> Array:
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def codec_offset(img_u8: Array, fps: float, tmp: str | Path) -> Array:
    """Per-channel mean shift (DN, BGR) that a round trip through the mp4v writer and
    OpenCV's decoder applies to `img_u8` (their colour conversions do not match exactly);
    adding it before encoding makes decoded frames unbiased."""
    import cv2

    from webcam3d import io

    path = Path(tmp)
    io.write_video(path, [img_u8, img_u8], fps, (img_u8.shape[1], img_u8.shape[0]))
    try:
        dec = next(f for _, f in io.iter_frames(path))
    finally:
        path.unlink(missing_ok=True)
    return np.round(img_u8.reshape(-1, 3).mean(0) - dec.reshape(-1, 3).astype(float).mean(0))


class SensorNoise:
    """Read + shot noise added to uint8 frames from a bank of pre-drawn noise fields shifted
    by random offsets (fast: two saturating cv2 ops per frame)."""

    def __init__(self, static_u8: Array, sigma: float, gain: float, rng: np.random.Generator, bank: int = 4, pad: int = 24, offset=(0.0, 0.0, 0.0)):
        import cv2

        self.cv2 = cv2
        H, W = static_u8.shape[:2]
        self.H, self.W, self.pad = H, W, pad
        self.rng = rng
        base = np.pad(static_u8.astype(np.float32), ((pad, pad), (pad, pad), (0, 0)), mode="edge")
        sd = np.sqrt(sigma**2 + gain * base)
        self.pos, self.neg = [], []
        for _ in range(bank):
            n = rng.standard_normal(base.shape, dtype=np.float32) * sd + np.asarray(offset, np.float32)
            self.pos.append(np.clip(np.rint(n), 0, 255).astype(np.uint8))
            self.neg.append(np.clip(np.rint(-n), 0, 255).astype(np.uint8))

    def __call__(self, frame: Array) -> Array:
        b = int(self.rng.integers(len(self.pos)))
        dy, dx = (int(v) for v in self.rng.integers(0, 2 * self.pad + 1, 2))
        p = self.pos[b][dy : dy + self.H, dx : dx + self.W]
        q = self.neg[b][dy : dy + self.H, dx : dx + self.W]
        return self.cv2.subtract(self.cv2.add(frame, p), q)
