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
        S = ss * ss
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
        ss = self.ss
        S = ss * ss
        Wss = self.W * ss
        out = self.static_u8.copy()
        empty = {k: np.zeros(0, np.int64 if k == "object_id" else float) for k in VIS_COLUMNS}
        if not len(ob):
            return out, empty
        alive = np.flatnonzero((ob.t_in <= t) & (t <= ob.t_out))
        if not len(alive):
            return out, empty
        alive = alive[np.argsort(self.kind_id[alive], kind="stable")]
        P = ob.position(t, alive)
        R = ob.rotation(t, alive)
        bb = self.boxes(P, R, self.half[alive])
        keep = np.flatnonzero(bb[:, 2] > bb[:, 0])
        if not len(keep):
            return out, empty
        # rays per object, contiguous, in object frames scaled by 1/size
        keys, objs, big, o_l, d_l = [], [], [], [], []
        for k in keep:
            x0, y0, x1, y1 = bb[k]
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
            size = ob.size[alive[k]]
            keys.append(key)
            objs.append(np.full(len(key), k, np.int64))
            big.append(np.full(len(key), not small))
            d_l.append(D.astype(float) @ R[k])
            o_l.append(np.broadcast_to((self.C - P[k]) @ R[k] / size, (len(key), 3)))
        key = np.concatenate(keys)
        lobj = np.concatenate(objs)
        isbig = np.concatenate(big)
        o = np.concatenate(o_l)
        d = np.concatenate(d_l)
        gid = alive[lobj]
        t_obj = np.full(len(key), np.inf)
        nrm = np.zeros((len(key), 3))
        prim = np.full(len(key), -1, np.int8)
        kid = self.kind_id[gid]
        bounds = np.flatnonzero(np.r_[True, kid[1:] != kid[:-1], True])
        for a, b in zip(bounds[:-1], bounds[1:]):
            # move ray origins to the point nearest the object (float64), then cast the
            # short remaining problem in float32 without cancellation
            oo, dd = o[a:b], d[a:b]
            s0 = -np.einsum("ij,ij->i", oo, dd)
            near = (oo + s0[:, None] * dd).astype(np.float32)
            tk, nk, pk = intersect_kind(KIND_ORDER[kid[a]], near, dd.astype(np.float32), (-s0).astype(np.float32))
            t_obj[a:b] = (tk + s0) * ob.size[gid[a:b]]
            nrm[a:b], prim[a:b] = nk, pk
        hit = np.flatnonzero(np.isfinite(t_obj))
        hb, hs = hit[isbig[hit]], hit[~isbig[hit]]
        n = len(alive)
        n_alone = np.bincount(lobj[hs], minlength=n) + S * np.bincount(lobj[hb], minlength=n)
        # small objects: depth test per sub-pixel sample, nearest object per sample
        # (written far to near, the last write wins)
        vs = hs[t_obj[hs] < self.depth_flat[key[hs]]]
        order = vs[np.argsort(-t_obj[vs], kind="stable")]
        self.buf[key[order]] = order
        ws = vs[self.buf[key[vs]] == vs]
        self.buf[key[vs]] = -1
        # big objects: one ray per pixel, depth-tested against the pixel's S static samples
        kb = key[hb]
        nvb = (t_obj[hb][:, None] < self.depth_flat[kb[:, None] + self.sub[None, :]]).sum(1)
        sel = nvb > 0
        vb, nvb = hb[sel], nvb[sel]
        pb = (key[vb] // Wss // ss) * self.W + (key[vb] % Wss) // ss
        order = np.argsort(-t_obj[vb], kind="stable")
        self.pbuf[pb[order]] = order
        wm = self.pbuf[pb] == np.arange(len(vb))
        self.pbuf[pb] = -1
        wb, wbn, wbp = vb[wm], nvb[wm], pb[wm]
        # merge: small samples in front of a big object's pixel take their share of it
        ps = (key[ws] // Wss // ss) * self.W + (key[ws] % Wss) // ss
        self.tpix[wbp] = t_obj[wb]
        keep = t_obj[ws] < self.tpix[ps]
        self.tpix[wbp] = np.inf
        ws, ps = ws[keep], ps[keep]
        np.add.at(self.cnt, ps, 1)
        wbw = np.maximum(0, np.minimum(wbn, S - self.cnt[wbp]))
        self.cnt[ps] = 0
        win = np.concatenate([ws, wb])
        wpix = np.concatenate([ps, wbp])
        wwt = np.concatenate([np.ones(len(ws), np.int64), wbw])
        sel = wwt > 0
        win, wpix, wwt = win[sel], wpix[sel], wwt[sel]
        # shade: albedo * (ambient + diffuse), hazed by distance
        nw = np.einsum("nij,nj->ni", R[lobj[win]], nrm[win])
        lam = np.clip(nw @ self.sun, 0, 1)
        amb = self.sky.ambient
        shade = np.where(self.emissive[gid[win]], 1.0, amb + (1 - amb) * lam)
        c = self.colours[gid[win], prim[win]] * shade[:, None]
        a = np.exp(-t_obj[win] / self.sky.haze_distance)[:, None]
        c = (c * a + np.asarray(self.sky.haze_rgb) * (1 - a))[:, ::-1] * wwt[:, None]  # BGR
        upix, inv = np.unique(wpix, return_inverse=True)
        acc = np.stack([np.bincount(inv, weights=c[:, ch], minlength=len(upix)) for ch in range(3)], 1)
        cnt = np.bincount(inv, weights=wwt, minlength=len(upix))
        newc = self.static_flat[upix] * (1 - cnt / S)[:, None] + acc / S
        out.reshape(-1, 3)[upix] = to_u8(newc)
        if owner is not None:
            of = owner.reshape(-1)
            of[key[ws]] = gid[ws]
            big_w = wb[wbw > 0]
            of[(key[big_w][:, None] + self.sub[None, :]).ravel()] = np.repeat(gid[big_w], S)
        # per-object records: visible mask bbox (pixel edges), visible fraction
        lw = lobj[win]
        px, py = wpix % self.W, wpix // self.W
        n_vis = np.bincount(lw, weights=wwt, minlength=n)
        drawn = np.flatnonzero(n_alone > 0)
        x0 = np.full(n, np.nan)
        y0, x1, y1 = x0.copy(), x0.copy(), x0.copy()
        if len(win):
            so = np.argsort(lw, kind="stable")
            lws = lw[so]
            starts = np.flatnonzero(np.r_[True, lws[1:] != lws[:-1]])
            ids = lws[starts]
            x0[ids] = np.minimum.reduceat(px[so], starts)
            x1[ids] = np.maximum.reduceat(px[so], starts) + 1
            y0[ids] = np.minimum.reduceat(py[so], starts)
            y1[ids] = np.maximum.reduceat(py[so], starts) + 1
        uvc, _ = self.cam.project(P[drawn])
        order = np.argsort(alive[drawn])
        drawn = drawn[order]
        uvc = uvc[order]
        rec = {
            "object_id": alive[drawn].astype(np.int64),
            "x": uvc[:, 0],
            "y": uvc[:, 1],
            "x0": x0[drawn],
            "y0": y0[drawn],
            "x1": x1[drawn],
            "y1": y1[drawn],
            "visible_fraction": n_vis[drawn] / n_alone[drawn],
            "pixels": n_vis[drawn] / S,
        }
        return out, rec


def to_u8(img: Array) -> Array:
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def codec_offset(img_u8: Array, fps: float, tmp: str | Path) -> Array:
    """Per-channel mean shift (DN, BGR) that a round trip through the mp4v writer and
    OpenCV's decoder applies to `img_u8` (a colour-conversion mismatch of about -2 DN);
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
