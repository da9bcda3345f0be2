"""Moving objects: shapes (unions of ellipsoids and boxes in the object frame), smooth paths
and per-ray intersection.

Object frame: x forward (along the velocity), y left, z up; the object's reference point
(its ground-truth centre) is the origin and lies inside the shape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from webcam3d.synth.spec import ObjectGroup

Array = np.ndarray

# primitive: (type, centre xyz, half sizes xyz, colour role); lengths in metres at size 1.
SHAPES: dict[str, list[tuple[str, tuple, tuple, str]]] = {
    "pedestrian": [
        ("ell", (0, 0, 0.0), (0.17, 0.24, 0.55), "primary"),
        ("ell", (0, 0, -0.5), (0.13, 0.17, 0.42), "secondary"),
        ("ell", (0, 0, 0.72), (0.11, 0.11, 0.13), "skin"),
    ],
    "car": [
        ("box", (0, 0, -0.2), (2.2, 0.9, 0.45), "primary"),
        ("box", (-0.3, 0, 0.45), (1.2, 0.8, 0.3), "glass"),
    ],
    "bike": [
        ("box", (0, 0, -0.5), (0.85, 0.07, 0.35), "dark"),
        ("ell", (-0.1, 0, 0.3), (0.2, 0.22, 0.42), "primary"),
        ("ell", (0.05, 0, 0.85), (0.11, 0.11, 0.13), "skin"),
    ],
    "ship": [
        ("box", (0, 0, 0.0), (20.0, 4.0, 2.5), "primary"),
        ("box", (-9.0, 0, 4.0), (5.0, 3.2, 2.0), "white"),
        ("box", (-9.5, 0, 7.0), (1.0, 1.0, 1.5), "dark"),
    ],
    "plane": [
        ("ell", (0, 0, 0), (19.0, 2.0, 2.0), "white"),
        ("ell", (1.0, 0, -0.6), (3.0, 17.0, 0.35), "white"),
        ("ell", (-16.5, 0, 3.0), (2.2, 0.25, 3.0), "primary"),
        ("ell", (-16.5, 0, 0.3), (1.5, 6.0, 0.25), "white"),
    ],
    "jet": [
        ("ell", (0, 0, 0), (7.5, 0.8, 0.8), "primary"),
        ("ell", (-1.0, 0, -0.1), (2.5, 4.6, 0.15), "primary"),
        ("ell", (-6.0, 0, 1.1), (1.2, 0.1, 1.1), "secondary"),
    ],
    "marker": [("ell", (0, 0, 0), (0.5, 0.5, 0.5), "white")],
}
GROUND_KINDS = {"pedestrian", "car", "bike", "ship"}

PALETTES = {
    "pedestrian": [(0.8, 0.1, 0.1), (0.1, 0.2, 0.6), (0.1, 0.1, 0.1), (0.9, 0.9, 0.85), (0.2, 0.5, 0.2), (0.9, 0.7, 0.1), (0.5, 0.3, 0.6)],
    "car": [(0.85, 0.85, 0.85), (0.05, 0.05, 0.05), (0.6, 0.05, 0.05), (0.1, 0.2, 0.5), (0.9, 0.8, 0.1), (0.5, 0.5, 0.52)],
    "bike": [(0.9, 0.3, 0.1), (0.1, 0.1, 0.3), (0.95, 0.95, 0.9), (0.2, 0.2, 0.2)],
    "ship": [(0.6, 0.05, 0.05), (0.1, 0.15, 0.35), (0.05, 0.05, 0.05), (0.9, 0.9, 0.9), (0.15, 0.35, 0.2)],
    "plane": [(0.1, 0.2, 0.6), (0.7, 0.1, 0.1), (0.9, 0.9, 0.9)],
    "jet": [(0.35, 0.37, 0.4), (0.85, 0.1, 0.1), (0.2, 0.3, 0.55), (0.92, 0.92, 0.92)],
    "marker": [(1.0, 1.0, 1.0)],
}
ROLES = {"white": (0.92, 0.92, 0.9), "dark": (0.08, 0.08, 0.09), "glass": (0.15, 0.18, 0.22), "skin": (0.85, 0.65, 0.5)}


@dataclass
class Objects:
    """N objects with sinusoid-perturbed straight lanes.

    p(t) = A + u * (m L + sign v (t - tm)) + perp * (off + a sin(w (t - tm) + ph)) + z_up * dz
    valid for t in [t_in, t_out] (while the lane coordinate lies in [0, L])."""

    kind: list[str]
    A: Array  # [N x 3]
    u: Array  # [N x 3] unit lane direction
    perp: Array  # [N x 3] horizontal unit normal of the lane
    L: Array  # [N]
    m: Array
    sign: Array
    v: Array
    tm: Array
    off: Array
    dz: Array
    amp: Array
    w: Array
    ph: Array
    size: Array
    colours: list[dict[str, Array]]

    def __len__(self) -> int:
        return len(self.kind)

    @property
    def eternal(self) -> Array:
        return np.array([k == "marker" for k in self.kind], bool)

    @property
    def t_in(self) -> Array:
        t = np.where(self.sign > 0, self.tm - self.m * self.L / self.v, self.tm - (1 - self.m) * self.L / self.v)
        return np.where(self.eternal, -np.inf, t)

    @property
    def t_out(self) -> Array:
        t = np.where(self.sign > 0, self.tm + (1 - self.m) * self.L / self.v, self.tm + self.m * self.L / self.v)
        return np.where(self.eternal, np.inf, t)

    def position(self, t: Array, ids: Array | None = None) -> Array:
        """Centres [N x 3] of objects `ids` (all if None) at times t (scalar or [N])."""
        ids = np.arange(len(self)) if ids is None else np.asarray(ids)
        t = np.broadcast_to(np.asarray(t, float), ids.shape)
        dt = t - self.tm[ids]
        lane = self.m[ids] * self.L[ids] + np.where(self.eternal[ids], 0.0, self.sign[ids] * self.v[ids] * dt)
        lat = self.off[ids] + self.amp[ids] * np.sin(self.w[ids] * dt + self.ph[ids])
        return (
            self.A[ids]
            + self.u[ids] * lane[:, None]
            + self.perp[ids] * lat[:, None]
            + np.array([0, 0, 1.0]) * self.dz[ids][:, None]
        )

    def velocity(self, t: Array, ids: Array | None = None) -> Array:
        ids = np.arange(len(self)) if ids is None else np.asarray(ids)
        t = np.broadcast_to(np.asarray(t, float), ids.shape)
        dt = t - self.tm[ids]
        dlat = self.amp[ids] * self.w[ids] * np.cos(self.w[ids] * dt + self.ph[ids])
        return self.u[ids] * (self.sign[ids] * self.v[ids])[:, None] + self.perp[ids] * dlat[:, None]

    def rotation(self, t: Array, ids: Array | None = None) -> Array:
        """world_from_object rotations [N x 3 x 3] (columns: forward, left, up)."""
        ids = np.arange(len(self)) if ids is None else np.asarray(ids)
        vel = self.velocity(t, ids)
        ground = np.array([self.kind[i] in GROUND_KINDS or self.kind[i] == "marker" for i in ids])
        vel = np.where(ground[:, None], vel * [1, 1, 0], vel)
        speed = np.linalg.norm(vel, axis=1, keepdims=True)
        fwd = np.where(speed > 1e-9, vel / np.maximum(speed, 1e-12), [1.0, 0, 0])
        left = np.cross([0, 0, 1.0], fwd)
        left /= np.maximum(np.linalg.norm(left, axis=1, keepdims=True), 1e-12)
        up = np.cross(fwd, left)
        return np.stack([fwd, left, up], axis=2)

    def half_extent(self, i: int) -> Array:
        """Half sizes (object frame) of the bounding box of object i's shape."""
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for _, c, h, _ in SHAPES[self.kind[i]]:
            lo = np.minimum(lo, np.subtract(c, h))
            hi = np.maximum(hi, np.add(c, h))
        return np.maximum(np.abs(lo), np.abs(hi)) * self.size[i]

    def extent(self, i: int) -> float:
        """Largest dimension (m) of object i's shape (length of a ship, height of a person)."""
        return float(2 * self.half_extent(i).max())


def ground_offset(kind: str) -> float:
    """Height of the reference point above the lane (pedestrian centre at 0.9 m, ...)."""
    return {"pedestrian": 0.9, "car": 0.75, "bike": 0.95, "ship": 0.5}.get(kind, 0.0)


def make_objects(groups: tuple[ObjectGroup, ...], t_lo: float, t_hi: float, rng: np.random.Generator) -> Objects:
    """Draw every object of every group: lane offsets, speeds, passing times in [t_lo, t_hi]."""
    cols = {k: [] for k in ("kind", "A", "u", "perp", "L", "m", "sign", "v", "tm", "off", "dz", "amp", "w", "ph", "size")}
    colours = []
    for g in groups:
        A = np.asarray(g.start, float) + [0, 0, ground_offset(g.kind)]
        B = np.asarray(g.end, float) + [0, 0, ground_offset(g.kind)]
        L = float(np.linalg.norm(B - A))
        u = (B - A) / max(L, 1e-9)
        perp = np.cross([0, 0, 1.0], u)
        perp = perp / np.linalg.norm(perp) if np.linalg.norm(perp) > 1e-9 else np.array([0, 1.0, 0])
        for _ in range(g.count):
            cols["kind"].append(g.kind)
            cols["A"].append(A)
            cols["u"].append(u)
            cols["perp"].append(perp)
            cols["L"].append(max(L, 1e-9))
            cols["m"].append(rng.uniform(*g.mid))
            sign = 1.0 if (not g.both_ways or rng.random() < 0.5) else -1.0
            cols["sign"].append(sign)
            cols["v"].append(rng.uniform(*g.speed) if g.kind != "marker" else 1e-9)
            cols["tm"].append(rng.uniform(t_lo, t_hi))
            # two-way lanes keep right: opposite directions use opposite halves of the lane
            off = rng.uniform(-g.spread, g.spread)
            cols["off"].append(-sign * abs(off) if g.both_ways else off)
            cols["dz"].append(rng.uniform(0, g.z_spread))
            cols["amp"].append(rng.uniform(0, g.wiggle))
            cols["w"].append(2 * np.pi / rng.uniform(*g.wiggle_period))
            cols["ph"].append(rng.uniform(0, 2 * np.pi))
            cols["size"].append(rng.uniform(*g.size))
            pal = PALETTES[g.kind]
            c1 = np.asarray(pal[rng.integers(len(pal))], float)
            c2 = np.asarray(pal[rng.integers(len(pal))], float)
            colours.append({"primary": c1 * rng.uniform(0.85, 1.1), "secondary": c2 * rng.uniform(0.85, 1.1), **{k: np.asarray(v) for k, v in ROLES.items()}})
    arr = {k: (np.array(v, float) if k != "kind" else v) for k, v in cols.items()}
    if not arr["kind"]:
        arr = {k: (np.zeros((0, 3)) if k in ("A", "u", "perp") else np.zeros(0)) for k in arr}
        arr["kind"] = []
    return Objects(colours=colours, **arr)


def intersect_object(kind: str, size: float, colours: dict, o: Array, d: Array) -> tuple[Array, Array, Array]:
    """Rays o + t d (object frame, o [3], d [N x 3] unit) against object shape (scaled).

    Returns (t [N], inf where missed; normal [N x 3] object frame; albedo [N x 3])."""
    n = len(d)
    t_best = np.full(n, np.inf)
    nrm = np.zeros((n, 3))
    alb = np.zeros((n, 3))
    for typ, c, h, role in SHAPES[kind]:
        c = np.asarray(c, float) * size
        h = np.asarray(h, float) * size
        oc = o - c
        if typ == "ell":
            os_ = oc / h
            ds = d / h
            a = np.sum(ds * ds, 1)
            b = 2 * ds @ os_
            cc = os_ @ os_ - 1.0
            disc = b * b - 4 * a * cc
            ok = disc >= 0
            sq = np.sqrt(np.where(ok, disc, 0))
            t = (-b - sq) / (2 * a)
            t = np.where(ok & (t > 0), t, np.inf)
            better = t < t_best
            if better.any():
                p = oc + t[better, None] * d[better]
                nn = p / h**2
                nrm[better] = nn / np.linalg.norm(nn, axis=1, keepdims=True)
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / d
                t1 = (-h - oc) * inv
                t2 = (h - oc) * inv
            tmin = np.minimum(t1, t2)
            tmax = np.maximum(t1, t2)
            tn = np.nanmax(tmin, axis=1)
            tf = np.nanmin(tmax, axis=1)
            t = np.where((tn <= tf) & (tn > 0), tn, np.inf)
            better = t < t_best
            if better.any():
                ax = np.nanargmax(tmin[better], axis=1)
                nn = np.zeros((better.sum(), 3))
                nn[np.arange(len(ax)), ax] = -np.sign(d[better][np.arange(len(ax)), ax])
                nrm[better] = nn
        t_best = np.where(better, t, t_best)
        alb[better] = colours[role]
    return t_best, nrm, alb
