"""The CSRT tracker (preset "csrt"): one OpenCV CSRT correlation tracker per object, started
from the background-subtraction detections."""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd

from webcam3d.tracking.conf import TrackerConf
from webcam3d.tracking.tables import rows_to_table


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of boxes [N x 4] and [M x 4] given as x, y (centre), w, h."""
    a0, a1 = a[:, None, :2] - a[:, None, 2:] / 2, a[:, None, :2] + a[:, None, 2:] / 2
    b0, b1 = b[None, :, :2] - b[None, :, 2:] / 2, b[None, :, :2] + b[None, :, 2:] / 2
    inter = np.clip(np.minimum(a1, b1) - np.maximum(a0, b0), 0, None).prod(axis=2)
    union = a[:, None, 2:].prod(axis=2) + b[None, :, 2:].prod(axis=2) - inter
    return inter / np.maximum(union, 1e-9)


class CsrtTracks:
    """One cv2 CSRT tracker per object, started from detections, stopped on failure or
    after `csrt_max_unsupported` detection rounds with no overlapping blob."""

    def __init__(self, conf: TrackerConf):
        self.c = conf
        self.active: list[list] = []  # [tracker, id, unsupported, box]
        self.rows: dict[int, list[tuple]] = {}
        self.next_id = 0

    def step(self, frame: int, bgr: np.ndarray, dets: np.ndarray | None) -> None:
        """One frame (BGR): advance the active trackers; with detections dets [N x 4] (x, y,
        w, h; None between detection rounds) stop the unsupported ones and start new ones."""
        c = self.c
        alive = []
        for tr in self.active:
            ok, box = tr[0].update(bgr)
            if not ok or box[2] <= 0 or box[3] <= 0:
                continue
            x, y, w, h = (float(v) for v in box)
            tr[3] = np.array([x + w / 2, y + h / 2, w, h])
            self.rows[tr[1]].append((frame, *tr[3]))
            alive.append(tr)
        self.active = alive
        if dets is None:
            return
        dets = dets[dets[:, 2] * dets[:, 3] >= c.csrt_min_area] if len(dets) else dets
        boxes = np.array([t[3] for t in self.active]).reshape(-1, 4)
        ov = _iou(boxes, dets) if len(boxes) and len(dets) else np.zeros((len(boxes), len(dets)))
        for i, tr in enumerate(self.active):
            tr[2] = 0 if (ov.shape[1] and ov[i].max() > 0.1) else tr[2] + 1
        self.active = [t for t in self.active if t[2] <= c.csrt_max_unsupported]
        H, W = bgr.shape[:2]
        for j in range(len(dets)):
            if (ov.shape[0] and ov[:, j].max() > 0.1) or len(self.active) >= c.csrt_max_trackers:
                continue
            x, y, w, h = dets[j]
            x0, y0 = int(max(0, x - w / 2)), int(max(0, y - h / 2))
            w1, h1 = int(min(W - x0, np.ceil(w))), int(min(H - y0, np.ceil(h)))
            if w1 < 4 or h1 < 4:
                continue
            params = cv2.TrackerCSRT_Params()
            params.template_size = c.csrt_template_size
            t = cv2.TrackerCSRT_create(params)
            t.init(bgr, (x0, y0, w1, h1))
            tid = self.next_id
            self.next_id += 1
            self.rows[tid] = [(frame, *dets[j])]
            self.active.append([t, tid, 0, dets[j].copy()])

    def finish(self) -> pd.DataFrame:
        """All tracks as a raw table (score 1)."""
        return rows_to_table(self.rows)
