"""Association of detections into tracks: batched constant-velocity Kalman filters with
Hungarian assignment, gating, merged-blob handling and optional blob splitting (MultiTracker)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from webcam3d.tracking.conf import TrackerConf
from webcam3d.tracking.detection import reported
from webcam3d.tracking.tables import array_to_table, empty_tracks


class MultiTracker:
    """Constant-velocity Kalman filters (state x, y, vx, vy per track, batched) with
    Hungarian assignment and gating, birth after `min_hits`, death after `max_gap` misses."""

    F = np.array([[1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]], float)
    H = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], float)

    def __init__(self, conf: TrackerConf):
        self.c = conf
        k = conf.detect_every  # one step = k frames: velocities per step, gaps in steps
        self.max_gap = max(1, -(-conf.max_gap // k))
        self.v_var = 25.0 * k * k
        q = (conf.process_noise * k * k) ** 2
        G = np.array([[0.5, 0], [0, 0.5], [1, 0], [0, 1]])
        self.Q = G @ G.T * q
        self.R = np.eye(2) * conf.measurement_noise**2
        self.x = np.zeros((0, 4))
        self.P = np.zeros((0, 4, 4))
        self.ids = np.zeros(0, int)
        self.hits = np.zeros(0, int)
        self.misses = np.zeros(0, int)
        self.merged = np.zeros(0, int)
        self.app = np.zeros(0)  # running mean grey of each track's foreground
        self.wh = np.zeros((0, 2))  # running mean box size (w, h)
        self.next_id = 0
        self.out: list[np.ndarray] = []  # per step: [k x 6] track id, frame, x, y, w, h
        self.confirmed: set[int] = set()

    def _update(self, frame: int, ti: np.ndarray, meas: np.ndarray, r_scale: float = 1.0) -> None:
        """Kalman update of tracks ti with measurements meas [k x 4+] (x, y, w, h, optional
        mean grey and reported box: Detector.detect columns)."""
        P = self.P[ti]
        S = P[:, :2, :2] + self.R * r_scale
        det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
        Si = np.stack([S[:, 1, 1], -S[:, 0, 1], -S[:, 1, 0], S[:, 0, 0]], axis=1).reshape(-1, 2, 2) / det[:, None, None]
        K = P[:, :, :2] @ Si
        y = meas[:, :2] - self.x[ti, :2]
        self.x[ti] = self.x[ti] + np.einsum("nij,nj->ni", K, y)
        self.P[ti] = P - K @ P[:, :2, :]
        self.out.append(np.column_stack([self.ids[ti], np.full(len(ti), frame), reported(meas)]))
        if meas.shape[1] > 4:
            g = meas[:, 4]
            old = self.app[ti]
            self.app[ti] = np.where(np.isfinite(old), 0.8 * old + 0.2 * g, g)
        self.wh[ti] = 0.8 * self.wh[ti] + 0.2 * meas[:, 2:4]
        self.hits[ti] += 1
        self.misses[ti] = 0

    def _split(self, inside: np.ndarray, merged_d: np.ndarray, dets: np.ndarray,
               pixels: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Measurements of the tracks inside merged blobs that are big enough to hold them
        (box area at least split_area_ratio x the largest member's typical box): the blob's
        foreground pixels are assigned to the nearest member (distance in units of the
        members' typical box sizes, seeded at their predictions, three k-means rounds; with
        split_assign "depth" by _split_depth). Returns the track indices and their measurements [k x dets columns] (x, y, the
        track's typical w, h; appearance columns the track's own)."""
        taken = np.zeros(len(self.x), bool)
        todo = []  # (det, members) of the blobs big enough for their members
        for j in np.flatnonzero(merged_d):
            mem = np.flatnonzero(inside[:, j] & ~taken)
            if len(mem) < 2:
                continue
            taken[mem] = True
            if self.c.split_min_aspect > 0 and (self.wh[mem, 1] < self.c.split_min_aspect * self.wh[mem, 0]).any():
                continue
            if dets[j, 2] * dets[j, 3] >= self.c.split_area_ratio * (self.wh[mem, 0] * self.wh[mem, 1]).max():
                todo.append((j, mem))
        tis, meas = [], []
        if not todo:
            return np.zeros(0, int), np.zeros((0, dets.shape[1]))
        row, px, py = pixels
        keep = np.isin(row, [j for j, _ in todo])
        row, px, py = row[keep], px[keep], py[keep]
        order = np.argsort(row, kind="stable")
        bounds = np.searchsorted(row[order], np.arange(len(dets) + 1))
        for j, mem in todo:
            sw, sh = self.wh[mem, 0], self.wh[mem, 1]
            sel = order[bounds[j]:bounds[j + 1]]
            if len(sel) < 4 * len(mem):
                continue
            x, y = px[sel] + 0.5, py[sel] + 0.5
            cx, cy = self.x[mem, 0].copy(), self.x[mem, 1].copy()
            if self.c.split_assign == "depth":
                m = self._split_depth(x, y, cx, cy, sw, sh, dets.shape[1])
                if m is not None:
                    if m.shape[1] > 4:
                        m[:, 4] = self.app[mem]
                    tis.append(mem)
                    meas.append(m)
                continue
            for _ in range(3):
                lab = np.argmin(((x[:, None] - cx) / sw) ** 2 + ((y[:, None] - cy) / sh) ** 2, axis=1)
                cnt = np.bincount(lab, minlength=len(mem))
                if (cnt == 0).any():
                    break
                cx = np.bincount(lab, weights=x, minlength=len(mem)) / cnt
                cy = np.bincount(lab, weights=y, minlength=len(mem)) / cnt
            else:
                m = np.full((len(mem), dets.shape[1]), np.nan)
                m[:, :4] = np.column_stack([cx, cy, sw, sh])
                if m.shape[1] > 4:
                    m[:, 4] = self.app[mem]
                tis.append(mem)
                meas.append(m)
        if not tis:
            return np.zeros(0, int), np.zeros((0, dets.shape[1]))
        return np.concatenate(tis), np.concatenate(meas)

    @staticmethod
    def _split_depth(x: np.ndarray, y: np.ndarray, cx: np.ndarray, cy: np.ndarray, sw: np.ndarray, sh: np.ndarray,
                     ncols: int) -> np.ndarray | None:
        """split_assign "depth": pixels (x, y) [P] (pixel centres) of one merged blob shared
        out among its k members (predicted centres cx, cy and typical sizes sw, sh [k]):
        inside several members' predicted boxes a pixel goes to the box reaching lowest in
        the image (the nearest object hides the others); outside all, the boxes grown by one
        pixel (prediction error) decide the same way; outside those, the nearest member in
        box units. Returns [k x ncols] measurements (the centroid of each member's pixels,
        its typical w, h; with ncols 9 (TrackerConf.centre "box") the reported box in columns
        5-8: the middle of the bounding box of its pixels inside its predicted box, its
        typical w, h; other columns NaN) or None when a member gets no pixel."""
        ax, ay = np.abs(x[:, None] - cx), np.abs(y[:, None] - cy)
        exact = (ax <= 0.5 * sw) & (ay <= 0.5 * sh)
        inside = (ax <= 0.5 * sw + 1) & (ay <= 0.5 * sh + 1)
        # the boxes themselves first, their one-pixel margins (prediction error) second
        inside = np.where(exact.any(axis=1)[:, None], exact, inside)
        bottom = np.where(inside, (cy + 0.5 * sh)[None, :], -np.inf)
        near = np.argmin(((x[:, None] - cx) / sw) ** 2 + ((y[:, None] - cy) / sh) ** 2, axis=1)
        lab = np.where(inside.any(axis=1), np.argmax(bottom, axis=1), near)
        k = len(cx)
        cnt = np.bincount(lab, minlength=k)
        if (cnt == 0).any():
            return None
        m = np.full((k, ncols), np.nan)
        m[:, 0] = np.bincount(lab, weights=x, minlength=k) / cnt
        m[:, 1] = np.bincount(lab, weights=y, minlength=k) / cnt
        m[:, 2], m[:, 3] = sw, sh
        if ncols >= 9:
            own = inside[np.arange(len(x)), lab]
            for i in range(k):
                sel = own & (lab == i)
                if sel.any():  # pixel centres: the box spans half a pixel beyond them
                    m[i, 5] = 0.5 * (x[sel].min() + x[sel].max())
                    m[i, 6] = 0.5 * (y[sel].min() + y[sel].max())
                    m[i, 7], m[i, 8] = sw[i], sh[i]
        return m

    def _assign(self, dets: np.ndarray, dx: np.ndarray, dy: np.ndarray, adx: np.ndarray, ady: np.ndarray,
                gate: np.ndarray, confirmed: np.ndarray, skip_t: np.ndarray, skip_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hungarian assignment of predictions to detections (dx, dy: prediction minus
        detection, adx, ady their absolute values) within each track's gate, the tracks
        skip_t and detections skip_d left out. Returns the matched track and detection indices."""
        c = self.c
        # the cost of the pairs within the gate (distance, plus the appearance term),
        # else big; computed only where |dx| and |dy| are within it (hypot is at least
        # either, exactly): a fraction of the pairs
        pair = (adx <= gate[:, None]) & (ady <= gate[:, None]) & ~skip_t[:, None] & ~skip_d
        ti, di = np.nonzero(pair)
        d = np.hypot(dx[ti, di], dy[ti, di])
        ok = d <= gate[ti]
        ti, di, d = ti[ok], di[ok], d[ok]
        # confirmed tracks first: tentative ones pay a penalty larger than any gate
        cost_p = d + np.where(confirmed[ti], 0.0, 2 * c.gate_px)
        if c.appearance_weight > 0 and dets.shape[1] > 4:
            dg = np.abs(self.app[ti] - dets[di, 4])
            dg[np.isnan(dg)] = 0.0
            cost_p += c.appearance_weight * dg
        big = 1e6
        cost = np.full((len(self.x), len(dets)), big)
        cost[ti, di] = cost_p
        ti, di = linear_sum_assignment(cost)
        ok = cost[ti, di] < big
        return ti[ok], di[ok]

    def step(self, frame: int, dets: np.ndarray, pixels: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        """One frame: dets [N x 4+] x, y (centre), w, h, full-res pixels (then optional
        appearance columns); pixels (Detector.pixels()): each detection's foreground pixels,
        used to split merged blobs (split_area_ratio)."""
        n = len(self.x)
        if not n and not len(dets):
            return
        self._predict()
        matched_t = np.zeros(n, bool)
        matched_d = np.zeros(len(dets), bool)
        if n and len(dets):
            self._associate(frame, dets, pixels, matched_t, matched_d)
        self.misses[~matched_t] += 1
        self._drop_dead(matched_t)
        self._birth(frame, dets[~matched_d])

    def _predict(self) -> None:
        """Kalman prediction of all tracks: x += v; P = F P F^T + Q in closed form
        (F = [[I, I], [0, I]], 2 x 2 blocks)."""
        self.x[:, :2] += self.x[:, 2:]
        P = self.P
        P[:, :2, :] += P[:, 2:, :]
        P[:, :, :2] += P[:, :, 2:]
        P += self.Q

    def _associate(self, frame: int, dets: np.ndarray, pixels: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
                   matched_t: np.ndarray, matched_d: np.ndarray) -> None:
        """Assign the predicted tracks to the detections dets [N x 4+] and update them. A
        merged blob (a detection whose box holds the predictions of two or more confirmed
        tracks, merge_rule) updates none of them: they coast through the merge, unless it is
        big enough to hold them (split_area_ratio) and they are upright (split_min_aspect):
        then its pixels are shared out (_split). Marks the matched tracks and detections in
        matched_t [n] and matched_d [N] (in place)."""
        c = self.c
        confirmed = self.hits >= c.min_hits
        dx = np.subtract.outer(self.x[:, 0], dets[:, 0])
        dy = np.subtract.outer(self.x[:, 1], dets[:, 1])
        adx, ady = np.abs(dx), np.abs(dy)
        gate = self._gates(confirmed)
        inside, pre = self._merges(dets, dx, dy, adx, ady, gate, confirmed)
        merged_d = np.count_nonzero(inside, axis=0) >= 2
        merged_t = np.count_nonzero(inside[:, merged_d], axis=1) > 0 if merged_d.any() else np.zeros(len(self.x), bool)
        split_ti = np.zeros(0, int)
        if c.split_area_ratio > 0 and pixels is not None and merged_d.any():
            split_ti, split_meas = self._split(inside, merged_d, dets, pixels)
        self.merged[merged_t] += 1
        matched_t |= merged_t
        matched_d |= merged_d
        if pre is not None and not merged_d.any():
            ti, di = pre  # nothing left out: the same assignment
        else:
            ti, di = self._assign(dets, dx, dy, adx, ady, gate, confirmed, merged_t, merged_d)
        if len(ti):
            self._update(frame, ti, dets[di])
            self.merged[ti] = 0
            matched_t[ti] = True
            matched_d[di] = True
        if len(split_ti):
            self._update(frame, split_ti, split_meas, c.split_r_scale)
            self.merged[split_ti] = 0
        # a track merged for too long counts as missing
        self.misses[merged_t & (self.merged > 3 * self.max_gap)] += 1

    def _gates(self, confirmed: np.ndarray) -> np.ndarray:
        """Gate radius [n] of each track: gate_sigma innovation sigmas, clipped to
        [min_gate_px, gate_px]; at least birth_gate_px for tracks not yet confirmed."""
        c = self.c
        sig = np.sqrt(np.maximum(self.P[:, 0, 0], self.P[:, 1, 1]) + c.measurement_noise**2)
        gate = np.clip(c.gate_sigma * sig, c.min_gate_px, c.gate_px)
        # a young track does not know its velocity yet: fast objects need a wider gate
        return np.where(confirmed, gate, np.maximum(gate, c.birth_gate_px))

    def _merges(self, dets: np.ndarray, dx: np.ndarray, dy: np.ndarray, adx: np.ndarray, ady: np.ndarray,
                gate: np.ndarray, confirmed: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        """Which confirmed tracks' predictions lie in which detection's box: inside [n x N].
        Under merge_rule "unclaimed" a prediction inside two boxes, one of which the
        assignment without merges gives it, belongs to that one only (an object half hidden
        behind another one, detected on its own). Returns inside and that assignment (track
        and detection indices; None where the rule did not need it)."""
        inside = (adx <= 0.5 * dets[:, 2]) & (ady <= 0.5 * dets[:, 3])
        inside &= confirmed[:, None]
        pre = None
        if self.c.merge_rule == "unclaimed" and (np.count_nonzero(inside, axis=0) >= 2).any():
            no_t, no_d = np.zeros(len(self.x), bool), np.zeros(len(dets), bool)
            pre = ti, di = self._assign(dets, dx, dy, adx, ady, gate, confirmed, no_t, no_d)
            own = np.zeros_like(inside)
            own[ti, di] = inside[ti, di]
            inside &= own | ~own.any(axis=1, keepdims=True)
        return inside, pre

    def _drop_dead(self, matched_t: np.ndarray) -> None:
        """Remove the dead tracks: tentative tracks die at their first miss, confirmed ones
        after max_gap; record the confirmed ids first."""
        c = self.c
        dead = (~matched_t) & ((self.hits < c.min_hits) | (self.misses > self.max_gap))
        self.confirmed.update(self.ids[self.hits >= c.min_hits].tolist())
        keep = ~dead
        self.x, self.P, self.ids = self.x[keep], self.P[keep], self.ids[keep]
        self.hits, self.misses, self.merged = self.hits[keep], self.misses[keep], self.merged[keep]
        self.app = self.app[keep]
        self.wh = self.wh[keep]

    def _birth(self, frame: int, new: np.ndarray) -> None:
        """Start a tentative track at each unmatched detection new [m x 4+] (zero velocity)."""
        if not len(new):
            return
        c = self.c
        m = len(new)
        x = np.zeros((m, 4))
        x[:, :2] = new[:, :2]
        P = np.tile(np.diag([c.measurement_noise**2, c.measurement_noise**2, self.v_var, self.v_var]), (m, 1, 1))
        ids = np.arange(self.next_id, self.next_id + m)
        self.next_id += m
        self.out.append(np.column_stack([ids, np.full(m, frame), reported(new)]))
        self.x = np.vstack([self.x, x])
        self.P = np.concatenate([self.P, P])
        self.ids = np.concatenate([self.ids, ids])
        self.hits = np.concatenate([self.hits, np.ones(m, int)])
        self.misses = np.concatenate([self.misses, np.zeros(m, int)])
        self.merged = np.concatenate([self.merged, np.zeros(m, int)])
        self.app = np.concatenate([self.app, new[:, 4] if new.shape[1] > 4 else np.full(m, np.nan)])
        self.wh = np.concatenate([self.wh, new[:, 2:4]])

    def finish(self) -> pd.DataFrame:
        """All confirmed tracks as a raw table (measured rows only, score 1)."""
        self.confirmed.update(self.ids[self.hits >= self.c.min_hits].tolist())
        if not self.out:
            return empty_tracks()
        a = np.concatenate(self.out)
        a = a[np.isin(a[:, 0], np.fromiter(self.confirmed, float, len(self.confirmed)))]
        return array_to_table(a)
