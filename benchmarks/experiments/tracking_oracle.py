"""Oracle detections for the tracker (issue 3): how far the tracking targets can be reached
by association alone, given ideal detections, and by any detector that finds moving objects
as foreground blobs.

    PYTHONPATH=src .venv/bin/python benchmarks/experiments/tracking_oracle.py [--twins-dir results/twins] [--only croatia ...]
                                                                 [--touch-px 2] [--set key=value ...]

For every twin camera the twin's visibility table (the true visible box of each object in each
frame) replaces the detector, and the workflow's own association and post-processing run on
it (webcam3d.tracking.MultiTracker with the camera's TrackerConf, then post_process), scored
exactly as benchmarks/tracking.py scores the real tracks (webcam3d.evaluation.tracking.evaluate):

- "separate": one detection per object in view (visible box with at least `--min-pixels`
  visible pixels; centre the middle of the box): a perfect detector that sees every object
  on its own, even where it touches or is half hidden by another one. What remains is the
  association's own share of the misses.
- "merged": the same boxes, but boxes that touch (gap <= --touch-px, 2 px as in
  benchmarks/experiments/tracking_recall_misses.py) are joined into one detection, transitively: what a
  perfect background subtractor delivers, since touching objects form one foreground blob.
  This bounds every detector that finds objects by their difference to the background, ours
  included, with our association.

recall_bound_blobs: the largest recall that one point per blob (merged mode) can give, with
the best possible association (recall_bound): each blob matched, in each frame, to whichever
of its members serves recall best. A background subtractor sees touching objects as one blob,
so no detector that reports one point per blob can pass this, whatever it does after (a blob
split among the tracks inside it, split_area_ratio, goes beyond that, but only for members
that already have a track of their own). Boxes are
a little larger than silhouettes (a ship's box holds empty corners above its bow and stern),
so touching boxes may hide a thin gap between the pixels: the bound is close, not exact.

No appearance term (the detections carry no grey level) and no blob split (no pixels): both
act on image pixels. Compare with the real tracker's row in benchmarks/tracking.py; the
association's options go in with --set (merge_rule=inside: the rule before session 12).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "src"))
sys.path.insert(0, str(REPO / "benchmarks"))

from tracking import TWINS, _value, camera_conf, load_config, markdown  # noqa: E402

from webcam3d.evaluation.tracking import EvalConf, evaluate, meets_targets, visible_hits  # noqa: E402
from webcam3d.tracking import MultiTracker, make_conf, post_process  # noqa: E402


def blob_groups(vis: pd.DataFrame, touch_px: float, min_pixels: float) -> pd.DataFrame:
    """One camera's visibility rows of the objects in view with at least min_pixels visible
    pixels, with `blob`: a label per frame shared by the objects whose boxes touch (gap <=
    touch_px, transitively), i.e. the foreground blob they form together."""
    v = vis[(vis.visible_fraction > 0) & (vis.pixels >= min_pixels)].sort_values(["frame", "object_id"])
    labels = []
    for _, g in v.groupby("frame", sort=True):
        b = g[["x0", "y0", "x1", "y1"]].to_numpy(float)
        gx = np.maximum(b[None, :, 0] - b[:, None, 2], b[:, None, 0] - b[None, :, 2])
        gy = np.maximum(b[None, :, 1] - b[:, None, 3], b[:, None, 1] - b[None, :, 3])
        i, j = np.nonzero((gx <= touch_px) & (gy <= touch_px))
        labels.append(connected_components(coo_matrix((np.ones(len(i)), (i, j)), shape=(len(b),) * 2), directed=False)[1])
    return v.assign(blob=np.concatenate(labels) if labels else np.zeros(0, int))


def oracle_detections(groups: pd.DataFrame, merge_touching: bool) -> dict[int, np.ndarray]:
    """Per frame [N x 4] detections x, y (box middle), w, h: one per object of blob_groups'
    table, or, with merge_touching, one per blob (the bounding box of its objects' boxes)."""
    key = ["frame", "blob"] if merge_touching else ["frame", "object_id"]
    b = groups.groupby(key).agg(x0=("x0", "min"), y0=("y0", "min"), x1=("x1", "max"), y1=("y1", "max")).reset_index()
    xywh = np.column_stack([(b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2, b.x1 - b.x0, b.y1 - b.y0]).astype(float)
    return {int(f): xywh[idx] for f, idx in b.groupby("frame").indices.items()}


def recall_bound(groups: pd.DataFrame, vis: pd.DataFrame, fps: float, time_limit_s: float = 60.0) -> float:
    """Largest recall that one point per blob can give: the share of the evaluated objects
    (visible >= 2 s, EvalConf) recalled when each blob of each frame is matched to whichever
    of its members serves recall best (mixed-integer programme: x_o = object o recalled,
    y_of = o matched at its visible frame f; each blob-frame gives at most one match, a
    recalled object needs matches in covered_fraction of its visible frames). The matching
    radius is ignored, so the bound is generous. A blob detector reports one point per blob:
    whatever its association, its recall is at most this. After time_limit_s the solver's
    best proven bound is returned (still a bound, perhaps a looser one)."""
    conf = EvalConf()
    hit = visible_hits(pd.DataFrame({"object_id": [], "frame": []}), vis, fps, conf)
    objs = np.sort(hit.object_id.unique())
    if not len(objs):
        return float("nan")
    n_vis = hit.groupby("object_id").frame.nunique().reindex(objs).to_numpy()
    y = hit[["object_id", "frame"]].merge(groups[["object_id", "frame", "blob"]], on=["object_id", "frame"])
    o_idx = np.searchsorted(objs, y.object_id.to_numpy())
    bf = y.groupby(["frame", "blob"]).ngroup().to_numpy()  # blob-frame of each y
    ny, nx = len(y), len(objs)
    # variables: y (continuous 0..1), then x (binary); maximise sum x
    c = np.r_[np.zeros(ny), -np.ones(nx)]
    one_per_blob = coo_matrix((np.ones(ny), (bf, np.arange(ny))), shape=(bf.max() + 1 if ny else 0, ny + nx))
    cover = coo_matrix((np.r_[np.ones(ny), -conf.covered_fraction * n_vis], (np.r_[o_idx, np.arange(nx)],
                                                                        np.r_[np.arange(ny), ny + np.arange(nx)])),
                       shape=(nx, ny + nx))
    res = milp(c, integrality=np.r_[np.zeros(ny), np.ones(nx)], bounds=Bounds(0, 1),
               constraints=[LinearConstraint(one_per_blob, -np.inf, 1), LinearConstraint(cover, 0, np.inf)],
               options={"time_limit": time_limit_s})
    if res.status not in (0, 1) or res.get("mip_dual_bound") is None:
        raise RuntimeError(f"recall bound: {res.message}")
    # the solver's proof bound: optimal, or the best bound within the time limit (still a bound)
    return float(np.floor(-res.mip_dual_bound + 1e-6)) / nx


def track_oracle(dets: dict[int, np.ndarray], n_frames: int, fps: float, conf: dict) -> pd.DataFrame:
    """The workflow's association (MultiTracker, frames every detect_every as in track_video)
    and post-processing on given detections."""
    c = make_conf(conf)
    mt = MultiTracker(c)
    empty = np.zeros((0, 4))
    for j in range(0, n_frames, c.detect_every):
        mt.step(j, dets.get(j, empty))
    tracks, _ = post_process(mt.finish(), fps, c)
    return tracks


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--twins-dir", type=Path, default=REPO / "results/twins")
    ap.add_argument("--only", nargs="*", default=None, help="twin names (default all nine)")
    ap.add_argument("--touch-px", type=float, default=2.0, help="boxes this close form one blob (merged)")
    ap.add_argument("--min-pixels", type=float, default=1.0, help="fewer visible pixels: not detected")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="TrackerConf overrides")
    ap.add_argument("--out", type=Path, default=REPO / "results/benchmarks/tracking_oracle")
    args = ap.parse_args()
    overrides = {k: _value(v) for k, v in (s.split("=", 1) for s in args.set)}
    cfg = load_config([])
    rows = []
    for name in args.only or TWINS:
        gt = args.twins_dir / name / "ground_truth"
        if not (gt / "visibility.parquet").is_file():
            print(f"{name}: no twin in {args.twins_dir} (generate it: snakemake --cores 2 results/all_datasets)")
            continue
        vis_all = pd.read_parquet(gt / "visibility.parquet")
        cams = json.loads((gt / "cameras.json").read_text())
        for cam in sorted(cams):
            vis = vis_all[vis_all.camera == cam]
            fps = float(cams[cam]["fps"])
            conf = camera_conf(cfg, name, cam, overrides)
            n_frames = int(vis.frame.max()) + 1
            groups = blob_groups(vis, args.touch_px, args.min_pixels)
            bound = recall_bound(groups, vis, fps)
            for mode in ("separate", "merged"):
                dets = oracle_detections(groups, mode == "merged")
                m = evaluate(track_oracle(dets, n_frames, fps, conf), vis, fps)
                miss = ",".join(k for k, ok in meets_targets(m).items() if not ok and k != "fps_ratio")
                rows.append({"twin": name, "camera": cam, "oracle": mode, "n_gt_evaluated": m["n_gt_evaluated"],
                             "recall": m["recall"], "frame_recall": m["frame_recall"], "precision": m["precision"],
                             "id_switches_per_gt": m["id_switches_per_gt"],
                             "idsw_fragment_swap_dup": f"{m['id_switches_fragment']}/{m['id_switches_swap']}/"
                                                       f"{m['id_switches_duplicate']}",
                             "recall_bound_blobs": bound, "pass": "miss: " + miss if miss else "yes"})
                r = rows[-1]
                print(f"  {name}/{cam} {mode}: recall {r['recall']:.3f}, precision {r['precision']:.3f}, "
                      f"switches {r['id_switches_per_gt']:.3f} ({r['idsw_fragment_swap_dup']})", flush=True)
    if rows:
        df = pd.DataFrame(rows)
        args.out.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.out / "oracle.csv", index=False)
        md = markdown(df, list(df.columns))
        (args.out / "oracle.md").write_text(md)
        print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
