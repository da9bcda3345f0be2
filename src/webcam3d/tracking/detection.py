"""Blob detection: background subtraction on downscaled frames, morphology, connected
components, then each blob's centre and box refined at full resolution (Detector);
reported() picks the box a track reports."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.tracking.background import median_frames, subtractor
from webcam3d.tracking.conf import TrackerConf


def _kernel(r: int) -> np.ndarray | None:
    """Elliptic structuring element of radius r (None for r <= 0)."""
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)) if r > 0 else None


class Detector:
    """Background subtraction + morphology + blobs. detect(gray) -> [N x 5] x, y, w, h, mean
    grey (full-res pixels, centre in COLMAP convention; [N x 9] with TrackerConf.centre "box")."""

    def __init__(self, conf: TrackerConf, width: int, height: int):
        self.conf = conf
        self.width, self.height = width, height
        self.small = (max(8, round(width * conf.scale)), max(8, round(height * conf.scale)))
        self.sx = width / self.small[0]
        self.sy = height / self.small[1]
        self.bs = subtractor(conf)
        self.k_open, self.k_close = _kernel(max(conf.open_px, 0)), _kernel(conf.close_px)
        self.open_px = conf.open_px  # resolved by warmup() when auto (-1)
        self.speck_fraction = float("nan")
        r = conf.close_vertical_px
        self.k_vclose = np.ones((2 * r + 1, 1), np.uint8) if r > 0 else None
        r = conf.close_horizontal_px
        self.k_hclose = np.ones((1, 2 * r + 1), np.uint8) if r > 0 else None
        self._k3 = _kernel(1)
        # full-res column / row -> low-res pixel (flat index parts)
        lw, lh = self.small
        self._col_of = np.minimum((np.arange(width) / self.sx).astype(np.intp), lw - 1)
        self._row_of = np.minimum((np.arange(height) / self.sy).astype(np.intp), lh - 1) * lw
        self.bg: np.ndarray | None = None  # full-res grey background, float32
        self.bg8: np.ndarray | None = None  # the same, uint8
        self.noise = 2.0
        self.thr = max(conf.refine_min_diff, conf.refine_sigma * self.noise)
        self.n = 0  # frames detected
        self.n_seg = 0  # frames segmented (after the warm-up)
        self.max_area = conf.max_area_fraction * width * height
        self.lut: np.ndarray | None = None  # input grey levels -> full-range grey (luma input)
        self.box_centre = conf.centre == "box"
        self.interp = {"area": cv2.INTER_AREA, "linear": cv2.INTER_LINEAR, "nearest": cv2.INTER_NEAREST}[conf.downscale]
        self.gain = 1.0
        self.mapping = (1.0, 0.0)  # grey = a * input + b
        self.mask: np.ndarray | None = None  # low-res foreground of the last segmentation
        self._seg: tuple | None = None  # last segmentation: dets, grown label rows, bands
        self._fg: tuple | None = None  # last refinement's foreground pixels: blob row, x, y
        self.keep_pixels = conf.split_area_ratio > 0  # _fg is needed (blob split)
        self._returned: np.ndarray | None = None  # rows of the refined dets detect() returned (None: all)

    def set_input_mapping(self, a: float, b: float) -> None:
        """Frames come as decoder luma y with grey = a * y + b (limited-range video): the
        background subtractor sees full-range grey; refinement thresholds scale by 1 / a."""
        if abs(a - 1) < 0.02 and abs(b) < 2:
            return
        self.lut = np.clip(np.round(a * np.arange(256) + b), 0, 255).astype(np.uint8)
        self.gain = a
        self.mapping = (a, b)
        self.thr = max(self.conf.refine_min_diff / a, self.conf.refine_sigma * self.noise)

    def _small(self, gray: np.ndarray, full_range: bool = False) -> np.ndarray:
        """Downscaled full-range grey of an input frame (or of a full-range grey frame)."""
        small = cv2.resize(gray, self.small, interpolation=self.interp) if self.conf.scale < 1 else gray
        return small if (self.lut is None or full_range) else cv2.LUT(small, self.lut)

    def warmup(self, grays: list[np.ndarray], background: np.ndarray | None = None) -> None:
        """Learn the background from full-range grey frames (BGR converted) spread over the
        start of the video. The initial full-res background (converted to the input's grey
        levels) is `background` (full-range grey [H x W], e.g. the whole video's temporal
        median) or else the temporal median of (at most 9 of) the frames; all frames,
        downscaled, with pixels far from the downscaled background replaced by it (moving
        objects removed, sensor noise kept), train the background subtractor. Also decides
        the automatic opening from their speckle statistics."""
        if not grays:
            return
        if background is None:
            med = median_frames(grays[:: max(1, -(-len(grays) // 9))])
        else:
            med = background
        a, b = self.mapping
        self._set_bg(med if self.lut is None else (med.astype(np.float32) - b) / a)
        mid = grays[len(grays) // 2]
        d = np.abs(mid[::4, ::4].astype(np.float32) - med[::4, ::4])
        self.noise = max(0.5, 1.4826 * float(np.median(d))) / self.gain
        self.thr = max(self.conf.refine_min_diff / self.gain, self.conf.refine_sigma * self.noise)
        smalls = [self._small(g, full_range=True) for g in grays]
        small_bg = self._small(med, full_range=True)
        thr = self.thr * self.gain
        rate = max(1.0 / len(grays), 0.02)
        for sg in smalls:
            self.bs.apply(np.where(cv2.absdiff(sg, small_bg) > thr, small_bg, sg), learningRate=rate)
        # speckle statistics of the raw warm-up frames against the learnt model
        areas = [
            cv2.connectedComponentsWithStats(self.bs.apply(sg, learningRate=0))[2][1:, cv2.CC_STAT_AREA]
            for sg in smalls[:: max(1, len(smalls) // 20)]
        ]
        areas = np.concatenate(areas) if areas else np.zeros(0)
        self.speck_fraction = float((areas <= 2).mean()) if len(areas) else 0.0
        if self.conf.open_px < 0:
            self.open_px = 1 if self.speck_fraction > self.conf.speck_fraction else 0
            self.k_open = _kernel(self.open_px)

    def _update_noise(self, gray: np.ndarray) -> None:
        """Robust noise sigma of the difference to the background, and the refinement threshold."""
        if self.bg is None:
            return
        d = np.abs(gray[::4, ::4].astype(np.float32) - self.bg[::4, ::4])
        self.noise = max(0.5, 1.4826 * float(np.median(d)))
        self.thr = max(self.conf.refine_min_diff / self.gain, self.conf.refine_sigma * self.noise)

    def _set_bg(self, bg: np.ndarray) -> None:
        self.bg = bg.astype(np.float32)
        self.bg8 = np.clip(self.bg + 0.5, 0, 255).astype(np.uint8)

    def segment(self, gray: np.ndarray, learn: bool = True) -> tuple:
        """The low-resolution segmentation of one frame: OpenCV calls only (they release the
        GIL), touching no state but the background subtractor's, so a worker thread may run
        it ahead of detect() (TrackerConf.threads). Returns (small, mask, n_labels, labels,
        foreground pixels [M x 1 x 2] or None), consumed by detect(seg=...)."""
        c = self.conf
        self.n_seg += 1
        small = self._small(gray)
        # constant rate 1 / history (OpenCV's -1 uses 1 / frames seen, i.e. fast at the start):
        # a slow ship covering a pixel for hundreds of frames must not become background
        every = c.detect_every * (c.segment_every if c.refine else 1)
        mask = self.bs.apply(small, learningRate=min(1.0, every / max(c.history, 1)) if learn else 0)
        if c.detect_shadows:
            mask = cv2.threshold(mask, 200, 255, cv2.THRESH_BINARY)[1]
        if self.k_open is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self.k_open)
        if self.k_close is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self.k_close)
        if self.k_vclose is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self.k_vclose)
        if self.k_hclose is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self.k_hclose)
        # 16-bit labels where they fit (8-connected components: at most a quarter of the
        # pixels); else 32-bit, as float32 (exact to 2^24) since dilate() takes no int32
        small16 = mask.size <= 4 * 65535
        n, labels = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_16U if small16 else cv2.CV_32S)
        if not small16:
            labels = labels.astype(np.float32)
        pts = cv2.findNonZero(mask) if n > 1 else None
        return small, mask, n, labels, pts

    def detect(self, gray: np.ndarray, learn: bool = True, segment: bool = True, seg: tuple | None = None) -> np.ndarray:
        """Blobs of one frame (full-range grey or decoder luma, full resolution):
        [N x 5] x, y (centroid, full-res px, COLMAP convention), w, h, mean grey; with
        TrackerConf.centre "box" [N x 9], columns 5-8 the reported box (x, y of its middle,
        w, h; reported()).
        segment=False (the frames between segmentations, TrackerConf.segment_every) reuses
        the last frame's low-res segmentation (blobs, their grown label regions) and only
        re-measures each blob at full resolution in this frame; blobs with too little
        full-res foreground there are dropped. Without refinement it always segments.
        seg: this frame's segment(gray, learn), computed ahead (else computed here)."""
        c = self.conf
        self.n += 1
        if self.bg is None:
            self._set_bg(gray)
        self._fg, self._returned = None, None
        if not segment and c.refine and self._seg is not None:
            dets, lab, bands = self._seg
            if not len(dets):
                return dets
            dets = dets.copy()
            good = self._refine(gray, lab, dets, bands)
            self._bg_update(gray, learn)
            self._returned = np.flatnonzero(good)
            return dets[good]
        if seg is None:
            seg = self.segment(gray, learn)
        self.mask = seg[1]
        dets, labels, keep = self._blobs(seg)
        if c.refine and len(dets):
            # grow each blob by one pixel (the higher label wins where two meet); kept as
            # (grown labels, flat; label -> row of dets) and looked up at refined pixels only
            grown = cv2.dilate(labels, self._k3)
            np.copyto(grown, labels, where=labels > 0)
            lab = (grown.reshape(-1), keep)
            bands = self._bands()
            self._seg = (dets.copy(), lab, bands)
            self._refine(gray, lab, dets, bands)
        else:
            self._seg = (dets[:0], None, [])
        self._bg_update(gray, learn)
        return dets

    def pixels(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The last detect()'s full-res foreground pixels by blob: (row of the returned dets,
        x, y) (integer pixel indices; COLMAP centre = index + 0.5), None without refinement."""
        if self._fg is None:
            return None
        row, px, py = self._fg
        if self._returned is not None:
            remap = np.full(int(row.max()) + 1 if len(row) else 1, -1)
            ok = self._returned[self._returned < len(remap)]
            remap[ok] = np.flatnonzero(self._returned < len(remap))
            row = remap[row]
            sel = row >= 0
            row, px, py = row[sel], px[sel], py[sel]
        return row, px, py

    def _bg_update(self, gray: np.ndarray, learn: bool) -> None:
        """Masked running-average update of the full-res background every bg_update_every
        frames (the last segmentation's foreground, dilated, is left out)."""
        c = self.conf
        if learn and c.bg_update_every > 0 and self.n % c.bg_update_every == 0 and self.mask is not None:
            fg = cv2.resize(cv2.dilate(self.mask, _kernel(2)), (self.width, self.height), interpolation=cv2.INTER_NEAREST)
            cv2.accumulateWeighted(gray, self.bg, c.bg_alpha, mask=cv2.bitwise_not(fg))
            self.bg8 = cv2.convertScaleAbs(self.bg)
            if self.n % (10 * c.bg_update_every) == 0:
                self._update_noise(gray)

    def _blobs(self, seg: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Blobs of a segmentation (segment()): the connected components' statistics computed
        from the foreground pixels only (a few % of the image; cheaper than OpenCV's
        full-image stats pass). Returns dets [N x 5] (x, y, w, h full-res, mean low-res
        grey; centre "box": [N x 9], the low-res box in columns 5-8), the label image and
        keep [n_labels] (label -> row of dets, -1 = dropped by area)."""
        small, _, n, labels, pts = seg
        if n <= 1:
            return np.zeros((0, 9 if self.box_centre else 5)), labels, np.full(max(n, 1), -1)
        pts = pts.reshape(-1, 2)
        px, py = pts[:, 0], pts[:, 1]
        lab = labels[py, px].astype(np.intp)
        order = np.argsort(lab, kind="stable")
        lab, px, py = lab[order], px[order], py[order]
        starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
        cnt = np.diff(np.r_[starts, len(lab)])
        x0, x1 = np.minimum.reduceat(px, starts), np.maximum.reduceat(px, starts)
        y0, y1 = np.minimum.reduceat(py, starts), np.maximum.reduceat(py, starts)
        sxm = np.add.reduceat(px.astype(np.float64), starts) / cnt
        sym = np.add.reduceat(py.astype(np.float64), starts) / cnt
        grey = np.add.reduceat(small[py, px].astype(np.float64), starts) / cnt
        area = cnt * (self.sx * self.sy)
        ok = (area >= self.conf.min_area) & (area <= self.max_area)
        keep = np.full(n, -1)
        keep[lab[starts][ok]] = np.arange(int(ok.sum()))
        dets = np.column_stack([
            (sxm[ok] + 0.5) * self.sx, (sym[ok] + 0.5) * self.sy,
            (x1 - x0 + 1)[ok] * self.sx, (y1 - y0 + 1)[ok] * self.sy, grey[ok],
        ])
        if self.box_centre:  # the reported box (reported()), low-res until refined
            mid = np.column_stack([(x0 + x1 + 1)[ok] * self.sx / 2, (y0 + y1 + 1)[ok] * self.sy / 2])
            dets = np.column_stack([dets, mid, dets[:, 2:4]])
        self._lbox = np.column_stack([x0[ok], y0[ok], x1[ok] + 1, y1[ok] + 1])  # low-res, exclusive
        return dets, labels, keep

    def _bands(self) -> list[tuple[int, int, int, int]]:
        """Full-res regions (x0, y0, x1, y1) that hold every blob's box grown by one low-res
        pixel: the boxes' row ranges merged into bands, each band as wide as its boxes."""
        b = self._lbox
        lo = np.maximum(np.floor((b[:, 1] - 1) * self.sy), 0).astype(int)
        hi = np.minimum(np.ceil((b[:, 3] + 1) * self.sy), self.height).astype(int)
        xl = np.maximum(np.floor((b[:, 0] - 1) * self.sx), 0).astype(int)
        xh = np.minimum(np.ceil((b[:, 2] + 1) * self.sx), self.width).astype(int)
        order = np.argsort(lo, kind="stable")
        lo, hi, xl, xh = lo[order], hi[order], xl[order], xh[order]
        reach = np.maximum.accumulate(hi)  # a band ends where no earlier box reaches further
        starts = np.flatnonzero(np.r_[True, lo[1:] > reach[:-1]])
        ends = np.r_[starts[1:], len(lo)] - 1
        bands = np.column_stack([np.minimum.reduceat(xl, starts), lo[starts],
                                 np.maximum.reduceat(xh, starts), reach[ends]])
        return [tuple(r) for r in bands.tolist()]

    def _refine(self, gray: np.ndarray, lab: tuple[np.ndarray, np.ndarray], dets: np.ndarray,
                bands: list[tuple[int, int, int, int]]) -> np.ndarray:
        """Replace the low-res centroids (and the reported boxes with centre="box") in `dets`
        by those of the full-res foreground (difference to the full-res background above
        threshold) lying within one low-res pixel of the blob's own low-res pixels (`lab`:
        (grown, keep): per low-res pixel, flat, the label of the blob grown by one pixel that
        holds it (0 = none; where two blobs are that close, the higher label takes the pixel),
        and per label the row of `dets` (-1 = none); `bands`: full-res regions holding the
        blobs, _bands()).
        Blobs with too little full-res foreground keep their values. Vectorised over all
        blobs (one pass over the foreground pixels). Returns [N] bool: refined."""
        parts = []
        for x0, y0, x1, y1 in bands:
            d = cv2.absdiff(gray[y0:y1, x0:x1], self.bg8[y0:y1, x0:x1])
            p = cv2.findNonZero(cv2.threshold(d, self.thr, 255, cv2.THRESH_BINARY)[1])
            if p is not None:
                parts.append(p.reshape(-1, 2) + np.array([x0, y0], np.int32))
        m = len(dets)
        if not parts:
            return np.zeros(m, bool)
        pts = np.concatenate(parts) if len(parts) > 1 else parts[0]
        grown, keep = lab
        row = keep[grown[self._row_of[pts[:, 1]] + self._col_of[pts[:, 0]]].astype(np.intp)]
        # moments without selecting the blobs' pixels first: pixels of no blob (row -1) go to
        # an extra bin m (integer sums, exact in float64)
        row[row < 0] = m
        if self.keep_pixels:
            sel = row < m
            if sel.any():
                self._fg = (row[sel], pts[sel, 0], pts[sel, 1])  # for pixels()
        m00 = np.bincount(row, minlength=m + 1)[:m]
        good = (m00 >= 0.25 * self.conf.min_area) & (m00 > 0)
        if good.any():
            p = pts.T.astype(np.float64)
            mx = np.bincount(row, weights=p[0], minlength=m + 1)[:m]
            my = np.bincount(row, weights=p[1], minlength=m + 1)[:m]
            dets[good, 0] = mx[good] / m00[good] + 0.5
            dets[good, 1] = my[good] / m00[good] + 0.5
            if self.box_centre:
                self._refine_boxes(dets, good, row, pts)
        return good

    @staticmethod
    def _refine_boxes(dets: np.ndarray, good: np.ndarray, row: np.ndarray, pts: np.ndarray) -> None:
        """The reported boxes (columns 5-8) of the refined blobs `good`: the bounding boxes of
        their full-res foreground pixels pts [P x 2] (row: their row of dets, len(dets) = no
        blob). They come band by band in raster order (_refine: findNonZero), so a run of
        consecutive pixels of one blob in one image row is ordered by x: the extents are
        taken over the runs' ends (far fewer than the pixels; no sort of the pixels)."""
        px, py = pts[:, 0], pts[:, 1]
        brk = np.flatnonzero((row[1:] != row[:-1]) | (py[1:] != py[:-1])) + 1
        first, last = np.r_[0, brk], np.r_[brk, len(row)] - 1
        order = np.argsort(row[first], kind="stable")
        first, last = first[order], last[order]
        r = row[first]
        starts = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
        r = r[starts]
        x0, x1 = np.minimum.reduceat(px[first], starts), np.maximum.reduceat(px[last], starts) + 1
        y0, y1 = np.minimum.reduceat(py[first], starts), np.maximum.reduceat(py[first], starts) + 1
        g = r < len(dets)
        g[g] = good[r[g]]
        r, x0, x1, y0, y1 = r[g], x0[g], x1[g], y0[g], y1[g]
        dets[r, 5], dets[r, 6] = (x0 + x1) / 2, (y0 + y1) / 2
        dets[r, 7], dets[r, 8] = x1 - x0, y1 - y0

    def background(self) -> np.ndarray | None:
        """The full-res background, full-range grey (uint8), or None before any frame."""
        if self.bg8 is None:
            return None
        return self.bg8 if self.lut is None else cv2.LUT(self.bg8, self.lut)


def reported(dets: np.ndarray) -> np.ndarray:
    """[N x 4] x, y, w, h that tracks report for detections or measurements (Detector.detect
    columns): the reported box (columns 5-8, TrackerConf.centre "box") where it is set, else
    the centroid and box (columns 0-3)."""
    if dets.shape[1] < 9:
        return dets[:, :4]
    box = dets[:, 5:9]
    return np.where(np.isfinite(box[:, :1]), box, dets[:, :4])
