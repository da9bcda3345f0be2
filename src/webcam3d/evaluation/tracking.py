"""Evaluation of 2D tracks against ground-truth object centres projected into a camera.

Ground truth: the `visibility.parquet` table of a synthetic twin (camera, frame, object_id,
x, y, x0, y0, x1, y1, visible_fraction; centres and boxes in distorted pixels, COLMAP
convention). The reference a track point is compared with is, by default
(`reference="box"`), the centre of the object's visible extent in the image: the middle of
the box (x0, y0)-(x1, y1) around its visible pixels. The projected object reference point
(x, y) is not what an image-based tracker can see: a ship's reference point sits 0.5 m
above the waterline while its visible hull, superstructure and mast extend about 4 m x size
above that, and a half-occluded object's visible middle is not its 3D centre.
`reference="point"` scores against (x, y) instead. For each frame, track points and
ground-truth centres are matched one-to-one within a radius of max(`min_radius_px`,
`radius_fraction` x the ground-truth box diagonal), as in CLEAR-MOT (Bernardin &
Stiefelhagen 2008; py-motmetrics): an object keeps the track it was last matched to while
that track is within the radius, the rest are matched by Hungarian assignment on the
distance (continuity per object, not per track: two tracks on one object cannot take turns
and count each turn as an identity switch). Metrics:

- recall: fraction of the ground-truth objects visible (visible_fraction >= `min_visible`)
  for at least `min_visible_s` seconds that are matched in at least `covered_fraction` of
  those visible frames;
- precision: fraction of track points matched to any ground-truth object that is in view
  (any visible_fraction > 0: points on half-occluded objects are not false positives);
- precision_on_object (diagnostic, no target): fraction of track points within the matching
  radius of some object in view, matched or not; precision_on_object - precision is the share
  of points that are extra tracks on an object (a duplicate, a part of a big object: false
  positives under one-to-one matching, as in CLEAR-MOT), 1 - precision_on_object the share
  off any object (clutter);
- track_precision: fraction of tracks whose points are matched, for the most part
  (> 50 %), to one ground-truth object;
- median_error_px: median centre distance of matched points (measured points only, bridged
  points are scored separately as median_error_bridged_px);
- id_switches_per_gt: identity switches (changes of the matched track id along a ground-truth
  object's matched frames, as in CLEAR-MOT: a change after frames without a match counts
  too) summed over the evaluated objects, divided by their number. Each switch from track a
  to track b at frame f is also classed (switch_kinds): "fragment" when a has no point at f
  or later (the object's track ended and a new one took over), "duplicate" when a still has
  a point at f within the matching radius of the object (two tracks on one object), else
  "swap" (a lives on elsewhere: the identities were exchanged or a drifted off).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment


@dataclass(frozen=True, kw_only=True)
class EvalConf:
    min_visible_s: float = 2.0
    """Objects visible for less than this are not counted in recall or ID switches."""
    min_visible: float = 0.5
    """A frame counts as visible when at least this fraction of the object is unoccluded."""
    covered_fraction: float = 0.5
    """An object is recalled when matched in at least this fraction of its visible frames."""
    min_radius_px: float = 5.0
    """Smallest matching radius, pixels."""
    radius_fraction: float = 0.5
    """Matching radius as a fraction of the ground-truth box diagonal."""
    reference: str = "box"
    """Ground-truth centre: "box" (middle of the visible extent, x0..x1, y0..y1) or "point"
    (the projected 3D reference point x, y of the object)."""

    def __post_init__(self) -> None:
        if self.reference not in ("box", "point"):
            raise ValueError(f"evaluation reference must be box or point, not {self.reference!r}")


def reference_centres(gt: pd.DataFrame, reference: str = "box") -> np.ndarray:
    """[N x 2] ground-truth centres (distorted px) of visibility rows: the middle of the
    visible box ("box") or the projected reference point ("point")."""
    if reference == "point":
        return gt[["x", "y"]].to_numpy(float)
    return np.column_stack([(gt.x0 + gt.x1).to_numpy(float) / 2, (gt.y0 + gt.y1).to_numpy(float) / 2])


def match_frames(tracks: pd.DataFrame, gt: pd.DataFrame, conf: EvalConf = EvalConf()) -> pd.DataFrame:
    """One row per track point: track_id, frame, score, object_id (-1 = unmatched), error (px),
    on_object (the point lies within the matching radius of some object in view, matched or
    not: a second track on an object or a part of a big one)."""
    out = tracks[["track_id", "frame", "x", "y", "score"]].copy()
    out["object_id"] = -1
    out["error"] = np.nan
    out["on_object"] = False
    if out.empty or gt.empty:
        return out
    gt = gt[gt.visible_fraction > 0]
    diag = np.hypot(gt.x1 - gt.x0, gt.y1 - gt.y0)
    c = reference_centres(gt, conf.reference)
    gt = gt.assign(radius=np.maximum(conf.min_radius_px, conf.radius_fraction * diag), cx=c[:, 0], cy=c[:, 1])
    gt_by_frame = {f: g for f, g in gt.groupby("frame")}
    obj = out.object_id.to_numpy().copy()
    err = out.error.to_numpy().copy()
    on = out.on_object.to_numpy().copy()
    xy = out[["x", "y"]].to_numpy()
    tid = out.track_id.to_numpy()
    last: dict[int, int] = {}  # object -> track it was last matched to (CLEAR-MOT continuity)
    for f, idx in sorted(out.groupby("frame").indices.items()):
        g = gt_by_frame.get(f)
        if g is None:
            continue
        gp = g[["cx", "cy"]].to_numpy()
        gid = g.object_id.to_numpy()
        d = np.linalg.norm(xy[idx][:, None] - gp[None], axis=2)
        ok_gate = d <= g.radius.to_numpy()[None]
        on[idx] = ok_gate.any(axis=1)
        # an object keeps the track it was last matched to while that track is within the
        # radius (CLEAR-MOT; py-motmetrics keeps it across frames without a match too); the
        # other objects and tracks are matched by Hungarian assignment on the distance
        prev = np.array([last.get(o, -2) for o in gid.tolist()])
        keep = ok_gate & (tid[idx][:, None] == prev[None, :])
        cost = np.where(ok_gate, d - 1e3 * keep, 1e6)
        ti, gi = linear_sum_assignment(cost)
        ok = cost[ti, gi] < 1e6
        ti, gi = ti[ok], gi[ok]
        obj[idx[ti]] = gid[gi]
        err[idx[ti]] = d[ti, gi]
        last.update(zip(gid[gi].tolist(), tid[idx[ti]].tolist()))
    out["object_id"], out["error"], out["on_object"] = obj, err, on
    return out


def evaluate(tracks: pd.DataFrame, gt: pd.DataFrame, fps: float, conf: EvalConf = EvalConf()) -> dict:
    """Metrics (see module docstring) of one camera's tracks against its ground truth rows.

    tracks: schemas.TRACKS table; gt: visibility rows of this camera; fps: camera frame rate.
    """
    m = match_frames(tracks, gt, conf)
    matched = m[m.object_id >= 0]
    # recall over visible frames of evaluated objects
    hit = visible_hits(m, gt, fps, conf)
    n_vis = hit.groupby("object_id").frame.nunique()
    evaluated = n_vis.index
    cover = hit.hit.groupby(hit.object_id).mean() if len(hit) else pd.Series(dtype=float)
    recalled = int((cover >= conf.covered_fraction).sum())
    kinds = switch_kinds(m, gt, evaluated, conf)
    sw = sum(kinds.values())
    # track-level precision: majority of a track's points on one object
    tp_tracks = 0
    for _, g in m.groupby("track_id"):
        counts = g.object_id[g.object_id >= 0].value_counts()
        tp_tracks += int(len(counts) and counts.iloc[0] > 0.5 * len(g))
    measured = matched[matched.score > 0]
    bridged = matched[matched.score <= 0]
    n_eval = len(evaluated)
    return {
        "n_gt_objects": int(gt.object_id.nunique()),
        "n_gt_evaluated": n_eval,
        "n_recalled": recalled,
        "recall": recalled / n_eval if n_eval else float("nan"),
        "frame_recall": float(cover.mul(n_vis.reindex(cover.index)).sum() / n_vis.reindex(evaluated).sum())
        if n_eval
        else float("nan"),
        "n_tracks": int(tracks.track_id.nunique()) if len(tracks) else 0,
        "n_points": len(m),
        "precision": len(matched) / len(m) if len(m) else float("nan"),
        "precision_on_object": float(m.on_object.mean()) if len(m) else float("nan"),
        "track_precision": tp_tracks / m.track_id.nunique() if len(m) else float("nan"),
        "median_error_px": float(measured.error.median()) if len(measured) else float("nan"),
        "median_error_bridged_px": float(bridged.error.median()) if len(bridged) else float("nan"),
        "id_switches": sw,
        "id_switches_per_gt": sw / n_eval if n_eval else float("nan"),
        "id_switches_fragment": kinds["fragment"],
        "id_switches_swap": kinds["swap"],
        "id_switches_duplicate": kinds["duplicate"],
    }


def visible_hits(m: pd.DataFrame, gt: pd.DataFrame, fps: float, conf: EvalConf = EvalConf()) -> pd.DataFrame:
    """The visible frames (visible_fraction >= min_visible) of the objects that recall
    evaluates (visible for at least min_visible_s): their visibility rows, with hit = the
    object is matched there (match_frames output `m`)."""
    vis = gt[gt.visible_fraction >= conf.min_visible]
    n_vis = vis.groupby("object_id").frame.nunique()
    vis = vis[vis.object_id.isin(n_vis.index[n_vis >= conf.min_visible_s * fps])]
    matched = m.loc[m.object_id >= 0, ["object_id", "frame"]].drop_duplicates()
    hit = vis.merge(matched, how="left", on=["object_id", "frame"], indicator=True)
    return hit.assign(hit=(hit._merge == "both").to_numpy()).drop(columns="_merge")


def switch_kinds(m: pd.DataFrame, gt: pd.DataFrame, objects, conf: EvalConf = EvalConf()) -> dict[str, int]:
    """Identity switches of the ground-truth objects `objects` in match_frames output `m`,
    counted by kind (module docstring): {"fragment", "swap", "duplicate"} -> count."""
    out = {"fragment": 0, "swap": 0, "duplicate": 0}
    matched = m[(m.object_id >= 0) & m.object_id.isin(objects)].sort_values("frame", kind="stable")
    if matched.empty:
        return out
    last = m.groupby("track_id").frame.max()
    pos = m.set_index(["track_id", "frame"])[["x", "y"]]
    g_all = gt[gt.visible_fraction > 0]
    c = reference_centres(g_all, conf.reference)
    diag = np.hypot(g_all.x1 - g_all.x0, g_all.y1 - g_all.y0).to_numpy()
    ref = pd.DataFrame({"cx": c[:, 0], "cy": c[:, 1], "r": np.maximum(conf.min_radius_px, conf.radius_fraction * diag)},
                       index=pd.MultiIndex.from_arrays([g_all.object_id.to_numpy(), g_all.frame.to_numpy()]))
    for oid, g in matched.groupby("object_id"):
        ids, frames = g.track_id.to_numpy(), g.frame.to_numpy()
        for k in np.flatnonzero(ids[1:] != ids[:-1]) + 1:
            a, f = int(ids[k - 1]), int(frames[k])
            if last[a] < f:
                out["fragment"] += 1
                continue
            near = False
            if (a, f) in pos.index and (oid, f) in ref.index:
                xa, ya = pos.loc[(a, f)]
                cx, cy, r = ref.loc[(oid, f)]
                near = bool(np.hypot(xa - cx, ya - cy) <= r)
            out["duplicate" if near else "swap"] += 1
    return out


TARGETS = {"recall": 0.80, "precision": 0.90, "median_error_px": 2.0, "id_switches_per_gt": 0.2, "fps_ratio": 0.5}
"""Acceptance targets of the tracker (recall/precision at least, error/switches below, ratio at least)."""


def meets_targets(metrics: dict) -> dict[str, bool]:
    """Which targets a row of metrics meets (NaN never meets a target)."""
    ok = {}
    for k, v in TARGETS.items():
        x = metrics.get(k, float("nan"))
        if x is None or not np.isfinite(x):
            ok[k] = False
        elif k in ("median_error_px",):
            ok[k] = x <= v
        elif k == "id_switches_per_gt":
            ok[k] = x < v
        else:
            ok[k] = x >= v
    return ok
