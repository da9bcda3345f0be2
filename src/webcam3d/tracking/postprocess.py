"""The steps after the last frame: track pieces linked across gaps, the parts of one rigid
object grouped, duplicates, short and stationary tracks dropped, gaps bridged (post_process)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from webcam3d.tracking.conf import TrackerConf
from webcam3d.tracking.tables import empty_tracks


def _groups(tracks: pd.DataFrame) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """Tracks sorted by (track_id, frame) and the start/stop row of each track."""
    t = tracks.sort_values(["track_id", "frame"], kind="stable").reset_index(drop=True)
    ids = t.track_id.to_numpy()
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    stops = np.r_[starts[1:], len(ids)]
    return t, starts, stops


def bridge_gaps(tracks: pd.DataFrame) -> pd.DataFrame:
    """Fill missing frames inside each track by linear interpolation (score 0)."""
    if tracks.empty:
        return empty_tracks()
    t, starts, stops = _groups(tracks)
    f = t.frame.to_numpy()
    ids = t.track_id.to_numpy()
    cols = {c: t[c].to_numpy(float) for c in ("x", "y", "w", "h", "score")}
    out = {k: [] for k in ("track_id", "frame", "x", "y", "w", "h", "score")}
    for a, b in zip(starts, stops):
        ff = f[a:b]
        frames = np.arange(ff[0], ff[-1] + 1)
        out["track_id"].append(np.full(len(frames), ids[a]))
        out["frame"].append(frames)
        for c in ("x", "y", "w", "h"):
            out[c].append(np.interp(frames, ff, cols[c][a:b]) if len(frames) != len(ff) else cols[c][a:b])
        sc = np.zeros(len(frames))
        sc[ff - ff[0]] = cols["score"][a:b]
        out["score"].append(sc)
    df = pd.DataFrame({k: np.concatenate(v) for k, v in out.items()})
    return df.astype({"track_id": np.int64, "frame": np.int64})


def _ends(tracks: pd.DataFrame, k: int = 8) -> pd.DataFrame:
    """Per track: first/last frame, typical size, and at each end an anchor (frame and
    position of the first/last full-size point: a partly hidden object's centre is biased)
    with the velocity of a line fit over the k full-size points there."""
    t, starts, stops = _groups(tracks)
    f = t.frame.to_numpy(float)
    xy = t[["x", "y"]].to_numpy()
    w, h = t.w.to_numpy(), t.h.to_numpy()
    area = w * h
    ids = t.track_id.to_numpy()
    recs = []
    for a, b in zip(starts, stops):
        full = area[a:b] >= 0.7 * np.median(area[a:b])
        ff_all, pp_all = (f[a:b][full], xy[a:b][full]) if full.sum() >= 2 else (f[a:b], xy[a:b])
        rec = [ids[a], f[a], f[b - 1], float(np.median(np.minimum(w[a:b], h[a:b])))]
        for head in (True, False):
            ff, pp = (ff_all[:k], pp_all[:k]) if head else (ff_all[-k:], pp_all[-k:])
            if len(ff) >= 2 and ff[-1] > ff[0]:
                fc = ff - ff.mean()
                v = (fc[:, None] * (pp - pp.mean(axis=0))).sum(axis=0) / (fc**2).sum()
            else:
                v = np.zeros(2)
            i = 0 if head else -1
            rec += [ff[i], *pp[i], *v]
        recs.append(rec)
    cols = ["track_id", "start", "end", "size", "sf", "sx", "sy", "svx", "svy", "ef", "ex", "ey", "evx", "evy"]
    return pd.DataFrame(recs, columns=cols)


def link_tracklets(tracks: pd.DataFrame, conf: TrackerConf) -> tuple[pd.DataFrame, int]:
    """Join track pieces: track B continues track A when B starts 1..link_gap frames after A
    ends and each end, extrapolated at constant velocity across the gap, lands within
    link_px + link_px_per_frame * gap + half the object size (min of w, h) of the other (Hungarian on the mean of both misses).
    Returns the relabelled tracks and the number of links."""
    if tracks.empty or conf.link_gap <= 0:
        return tracks, 0
    e = _ends(tracks)
    n = len(e)
    gap = e.start.to_numpy()[None, :] - e.end.to_numpy()[:, None]  # [A x B]
    ok = (gap >= 1) & (gap <= conf.link_gap)
    if not ok.any():
        return tracks, 0
    span = e.sf.to_numpy()[None, :] - e.ef.to_numpy()[:, None]  # between the anchors
    fwd = np.hypot(
        e.ex.to_numpy()[:, None] + e.evx.to_numpy()[:, None] * span - e.sx.to_numpy()[None, :],
        e.ey.to_numpy()[:, None] + e.evy.to_numpy()[:, None] * span - e.sy.to_numpy()[None, :],
    )
    bwd = np.hypot(
        e.sx.to_numpy()[None, :] - e.svx.to_numpy()[None, :] * span - e.ex.to_numpy()[:, None],
        e.sy.to_numpy()[None, :] - e.svy.to_numpy()[None, :] * span - e.ey.to_numpy()[:, None],
    )
    cost = 0.5 * (fwd + bwd)
    # a partly hidden object's centre shifts by up to half its size
    size = np.maximum(e["size"].to_numpy()[:, None], e["size"].to_numpy()[None, :])
    lim = conf.link_px + conf.link_px_per_frame * gap + 0.5 * size
    cost = np.where(ok & (fwd <= lim) & (bwd <= lim), cost, 1e6)
    ai, bi = linear_sum_assignment(cost)
    keep = cost[ai, bi] < 1e6
    nxt = dict(zip(ai[keep].tolist(), bi[keep].tolist()))
    root = np.arange(n)
    for a in sorted(nxt, key=lambda a: e.start.iloc[a]):
        root[nxt[a]] = root[a]
    # follow chains to their first piece
    for i in range(n):
        r = i
        while root[r] != r:
            r = root[r]
        root[i] = r
    mapping = dict(zip(e.track_id.tolist(), e.track_id.to_numpy()[root].tolist()))
    out = tracks.assign(track_id=tracks.track_id.map(mapping).astype(np.int64))
    out = out.sort_values(["track_id", "frame"]).drop_duplicates(["track_id", "frame"]).reset_index(drop=True)
    return out, int(keep.sum())


def group_tracks(tracks: pd.DataFrame, fps: float, conf: TrackerConf) -> tuple[pd.DataFrame, int]:
    """Join the tracks of one rigid object's parts (TrackerConf.group_*): tracks A and B are
    parts of one object when, over their common frames (at least group_min_s seconds and
    group_min_overlap of the shorter track), their boxes are within group_px of each other
    (gap between the boxes; in 80 % of the frames) and the offset between their centres
    stays within group_tol_px of its median (90th percentile). Pairs are joined
    transitively (connected components); a group's box per frame is the union of its
    members' boxes there, its centre the middle of that box, its score the members' best.
    Returns the tracks with each group as one track (id of its first member) and the
    number of tracks joined into another."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if tracks.empty or conf.group_px <= 0:
        return tracks, 0
    t = tracks[["track_id", "frame", "x", "y", "w", "h"]]
    pairs = t.merge(t, on="frame", suffixes=("_a", "_b"))
    pairs = pairs[pairs.track_id_a < pairs.track_id_b]
    if pairs.empty:
        return tracks, 0
    dx = (pairs.x_b - pairs.x_a).to_numpy()
    dy = (pairs.y_b - pairs.y_a).to_numpy()
    gap = np.maximum(np.abs(dx) - 0.5 * (pairs.w_a + pairs.w_b).to_numpy(),
                     np.abs(dy) - 0.5 * (pairs.h_a + pairs.h_b).to_numpy())
    p = pd.DataFrame({"a": pairs.track_id_a.to_numpy(), "b": pairs.track_id_b.to_numpy(), "dx": dx, "dy": dy,
                      "near": gap <= conf.group_px})
    # only pairs that are near at all; then per pair: common frames, nearness, offset drift
    near_any = p.groupby(["a", "b"]).near.transform("any").to_numpy()
    p = p[near_any]
    if p.empty:
        return tracks, 0
    g = p.groupby(["a", "b"])
    med = g[["dx", "dy"]].transform("median")
    p = p.assign(dev=np.hypot(p.dx - med.dx, p.dy - med.dy))
    g = p.groupby(["a", "b"])
    st = pd.DataFrame({"n": g.size(), "near": g.near.mean(), "dev": g.dev.quantile(0.9)})
    length = tracks.groupby("track_id").size()
    shorter = np.minimum(length.reindex(st.index.get_level_values(0)).to_numpy(),
                         length.reindex(st.index.get_level_values(1)).to_numpy())
    every = max(1, conf.detect_every)
    ok = ((st.n.to_numpy() * every >= conf.group_min_s * fps) & (st.n.to_numpy() >= conf.group_min_overlap * shorter)
          & (st.near.to_numpy() >= 0.8) & (st.dev.to_numpy() <= conf.group_tol_px))
    if not ok.any():
        return tracks, 0
    ids = length.index.to_numpy()
    pos = {int(v): k for k, v in enumerate(ids)}
    a = np.array([pos[int(v)] for v in st.index.get_level_values(0)[ok]])
    b = np.array([pos[int(v)] for v in st.index.get_level_values(1)[ok]])
    n_comp, comp = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(len(ids), len(ids))), directed=False)
    root = pd.Series(ids, index=ids).groupby(comp).transform("min")  # smallest id of each group
    gid = tracks.track_id.map(root).astype(np.int64)
    x0, x1 = tracks.x - tracks.w / 2, tracks.x + tracks.w / 2
    y0, y1 = tracks.y - tracks.h / 2, tracks.y + tracks.h / 2
    u = pd.DataFrame({"track_id": gid, "frame": tracks.frame, "x0": x0, "x1": x1, "y0": y0, "y1": y1,
                      "score": tracks.score}).groupby(["track_id", "frame"], sort=True)
    u = u.agg(x0=("x0", "min"), x1=("x1", "max"), y0=("y0", "min"), y1=("y1", "max"), score=("score", "max")).reset_index()
    out = pd.DataFrame({"track_id": u.track_id.astype(np.int64), "frame": u.frame.astype(np.int64),
                        "x": (u.x0 + u.x1) / 2, "y": (u.y0 + u.y1) / 2, "w": u.x1 - u.x0, "h": u.y1 - u.y0,
                        "score": u.score.astype(float)})
    return out, int(len(ids) - n_comp)


def drop_duplicates(tracks: pd.DataFrame, conf: TrackerConf) -> tuple[pd.DataFrame, int]:
    """Drop a track that, over most (dup_fraction) of its frames, runs within dup_px of a
    longer track (one object followed twice, e.g. two fragments of one blob)."""
    from scipy.spatial import cKDTree

    if tracks.empty or conf.dup_px <= 0:
        return tracks, 0
    t = tracks.reset_index(drop=True)
    # same-frame pairs only: frames spread far apart along a third axis
    pts = np.column_stack([t.x.to_numpy(), t.y.to_numpy(), t.frame.to_numpy() * (10 * conf.dup_px + 1e3)])
    pairs = cKDTree(pts).query_pairs(conf.dup_px, output_type="ndarray")
    if not len(pairs):
        return tracks, 0
    ids = t.track_id.to_numpy()
    a, b = ids[pairs[:, 0]], ids[pairs[:, 1]]
    keep = a != b
    a, b = a[keep], b[keep]
    length = t.groupby("track_id").size()
    cnt = pd.Series(1, index=pd.MultiIndex.from_arrays([np.r_[a, b], np.r_[b, a]])).groupby(level=[0, 1]).sum()
    dropped: set[int] = set()
    for tid in length.sort_values(kind="stable").index:  # shortest first
        if tid not in cnt.index.get_level_values(0):
            continue
        partners = cnt.loc[tid]
        partners = partners[(partners >= conf.dup_fraction * length[tid]) & ~partners.index.isin(list(dropped))]
        if len(partners) and (length.reindex(partners.index).to_numpy() >= length[tid]).any():
            dropped.add(int(tid))
    return tracks[~tracks.track_id.isin(dropped)].reset_index(drop=True), len(dropped)


def filter_tracks(tracks: pd.DataFrame, fps: float, conf: TrackerConf) -> tuple[pd.DataFrame, dict]:
    """Drop too-short and stationary tracks, renumber ids 0..n-1 in order of first frame."""
    if tracks.empty:
        return empty_tracks(), {"short": 0, "stationary": 0}
    g = tracks.groupby("track_id")
    dur = (g.frame.max() - g.frame.min() + 1) / max(fps, 1e-6)
    med = g[["x", "y"]].transform("median")
    r = np.hypot(tracks.x - med.x, tracks.y - med.y).groupby(tracks.track_id).max()
    short = dur < conf.min_duration_s
    still = (~short) & (r < conf.min_motion_px)
    keep = dur.index[~short & ~still]
    out = tracks[tracks.track_id.isin(keep)].copy()
    first = out.groupby("track_id").frame.min().sort_values(kind="stable")
    out["track_id"] = out.track_id.map({t: i for i, t in enumerate(first.index)}).astype(np.int64)
    out = out.sort_values(["track_id", "frame"]).reset_index(drop=True)
    return out, {"short": int(short.sum()), "stationary": int(still.sum())}


def post_process(raw: pd.DataFrame, fps: float, conf: TrackerConf) -> tuple[pd.DataFrame, dict]:
    """The steps after the last frame, on the raw tracks (MultiTracker.finish): pieces
    linked across gaps, rigid parts grouped, duplicates dropped, short and stationary
    tracks dropped, gaps bridged. Returns the tracks (schemas.TRACKS) and the counts."""
    linked, n_links = link_tracklets(raw, conf)
    linked, n_grouped = group_tracks(linked, fps, conf)
    linked, n_dups = drop_duplicates(linked, conf)
    tracks, dropped = filter_tracks(linked, fps, conf)
    dropped |= {"links": n_links, "grouped": n_grouped, "duplicates": n_dups}
    return bridge_gaps(tracks), dropped
