"""Background models: GaussBackground, the OpenCV subtractors (MOG2, KNN) by TrackerConf,
and the per-pixel median of a few frames (median_frames)."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.tracking.conf import TrackerConf


class GaussBackground:
    """Per-pixel running Gaussian background (Wren et al. 1997, "Pfinder"): a mean and a
    variance per pixel, a pixel is foreground when its squared difference to the mean exceeds
    var_threshold variances. Background pixels update mean and variance at the learning
    rate, foreground pixels only the mean, at fg_rate x that rate (a passing object barely
    leaves a trace; one that stays is absorbed slowly). Variances are kept in
    [var_min, var_max] as in OpenCV's MOG2, whose apply(image, learningRate) -> mask (uint8,
    255 = foreground) it mimics, with a handful of whole-image OpenCV operations on one
    channel. A single mode: flickering backgrounds (waves, leaves) are
    better served by MOG2."""

    def __init__(self, var_threshold: float = 16.0, *, var_init: float = 15.0, var_min: float = 4.0,
                 var_max: float = 75.0, fg_rate: float = 0.1):
        self.t = float(var_threshold)
        self.var_init, self.var_min, self.var_max = var_init, var_min, var_max
        self.fg_rate = fg_rate
        self.mu: np.ndarray | None = None
        self.tv: np.ndarray | None = None  # var_threshold x variance

    def apply(self, image: np.ndarray, learningRate: float = -1) -> np.ndarray:  # noqa: N803 (OpenCV's name)
        f = image.astype(np.float32)
        if self.mu is None:
            self.mu, self.tv = f, np.full_like(f, self.t * self.var_init)
            return np.zeros(image.shape[:2], np.uint8)
        d = cv2.absdiff(f, self.mu)
        fg = cv2.compare(cv2.multiply(d, d), self.tv, cv2.CMP_GT)  # d^2 > var_threshold x var
        rate = learningRate if learningRate >= 0 else 0.005
        if rate > 0:
            bg = cv2.bitwise_not(fg)
            cv2.accumulateWeighted(f, self.mu, rate, mask=bg)
            cv2.accumulateWeighted(cv2.multiply(d, d, scale=self.t), self.tv, rate, mask=bg)
            if self.fg_rate > 0:
                cv2.accumulateWeighted(f, self.mu, rate * self.fg_rate, mask=fg)
            cv2.max(self.tv, self.t * self.var_min, dst=self.tv)
            cv2.min(self.tv, self.t * self.var_max, dst=self.tv)
        return fg


def median_frames(frames: list[np.ndarray]) -> np.ndarray:
    """Per-pixel median of a few frames (element n // 2 of the sorted n values, as
    np.partition gives it): an odd-even transposition sort with cv2.min / cv2.max, n rounds
    of whole-image compare-exchanges (meant for n up to about 15)."""
    p = list(frames)
    n = len(p)
    for r in range(n):
        for i in range(r % 2, n - 1, 2):
            p[i], p[i + 1] = cv2.min(p[i], p[i + 1]), cv2.max(p[i], p[i + 1])
    return p[n // 2]


def subtractor(conf: TrackerConf):
    """The background model of TrackerConf.method ("gauss", "knn", else MOG2), with
    apply(image, learningRate) -> uint8 mask (255 = foreground)."""
    if conf.method == "gauss":
        return GaussBackground(conf.var_threshold, fg_rate=conf.gauss_fg_rate)
    if conf.method == "knn":
        return cv2.createBackgroundSubtractorKNN(conf.history, conf.dist2_threshold, conf.detect_shadows)
    bs = cv2.createBackgroundSubtractorMOG2(conf.history, conf.var_threshold, conf.detect_shadows)
    bs.setNMixtures(conf.n_mixtures)
    return bs
