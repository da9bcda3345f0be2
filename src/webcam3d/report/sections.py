"""The sections of a dataset's report page: dataset facts, matching, calibration,
synchronisation and reconstruction tables. Every number is read from a workflow file (its
path is shown under each table); a stage whose files do not exist shows "not run", a stage
that ran and failed shows its status and reason; ground-truth columns when it is known."""

from __future__ import annotations

import html
from pathlib import Path

import pandas as pd

from webcam3d.evaluation.calibration import focal_error_pct
from webcam3d.evaluation.ground_truth import gt_focal_k, gt_sync
from webcam3d.evaluation.matching import gt_match_errors
from webcam3d.evaluation.sync import beta_error_s, pair_sync_truth
from webcam3d.report.collect import calib_fk, json_or_none, overall_error, stat
from webcam3d.report.figures import matches_figures, score_curve, single_view_figures, svg_curve, undistortion_figures
from webcam3d.report.html import NOT_RUN, flat, fmt, html_table, source_note, status_cell
from webcam3d.sources import NO_IMAGES, no_images_reason


def _tracks_only(c: dict, cams: list[str]) -> list[str]:
    """The cameras among `cams` whose camera.json says they have no images (`images: false`)."""
    return [cam for cam in cams if (c["camera_info"].get(cam) or {}).get("images", True) is False]


def dataset_section(c: dict) -> str:
    info, ci = c["info"], c["camera_info"]
    rows = []
    for cam in c["cameras"]:
        i = ci.get(cam) or {}
        g = c["gt"].get(cam, {})
        rows.append([cam, f'{i.get("width", "–")}x{i.get("height", "–")}', i.get("fps"), i.get("frames"), i.get("duration"),
                     "yes" if cam == info.get("reference") else "", g.get("fps"), g.get("t0")])
    if not rows:
        rows = [[f'<span class="notrun">{NOT_RUN}</span>', "", "", "", "", "", "", ""]]
    extra = []
    if info.get("twin"):
        extra.append(f"synthetic twin of <b>{html.escape(info['twin'])}</b>")
    if info.get("object_kinds"):
        extra.append("objects: " + html.escape(", ".join(info["object_kinds"])) + f" ({fmt(info.get('objects'))}, {fmt(info.get('objects_in_both'))} seen by all cameras)")
    return (
        '<section id="dataset"><h2>Dataset</h2>'
        + (f"<p>{'; '.join(extra)}</p>" if extra else "")
        + html_table("dataset-table", ["camera", "resolution", "fps", "frames", "duration (s)", "reference", "GT fps", "GT t0 (s)"],
                     rows, gt_cols={"GT fps", "GT t0 (s)"}, raw={0} if not c["cameras"] else set())
        + source_note(c["dir"] / "dataset.json", c["gt_dir"] and Path(c["gt_dir"]) / "cameras.json")
        + "</section>"
    )


def matching_section(c: dict) -> str:
    summary = c["dir"] / "matching.parquet"
    if summary.is_file():
        t = pd.read_parquet(summary)
        rows = []
        for r in t.itertuples():
            df = c["pair_tables"].get(r.pair, {}).get(f"verified_{r.matcher}_{r.estimator}")
            med, frac = gt_match_errors(c["gt"], r.pair, df)
            ratio = r.verified / r.tentative * 100 if r.tentative else None
            rows.append([r.pair, r.matcher, r.estimator, r.tentative, r.verified, ratio,
                         status_cell({"status": r.status, "reason": r.reason}), r.confidence, med, frac])
        return ('<section id="matching"><h2>Matching</h2>'
                + html_table("matching-table", ["pair", "matcher", "estimator", "tentative", "verified", "inliers (%)", "status",
                                                "confidence", "GT Sampson median (px)", "GT-consistent (%)"], rows,
                             gt_cols={"GT Sampson median (px)", "GT-consistent (%)"}, raw={6})
                + source_note(summary, c["dir"] / "pairs/*/verified_*.parquet", c["gt_dir"] and Path(c["gt_dir"]) / "cameras.json")
                + matches_figures(c) + "</section>")
    rows = []
    for p in c["pairs"]:
        tabs = c["pair_tables"].get(p, {})
        recs = {k: v for k, v in c["pair_json"].get(p, {}).items() if k not in ("sync", "calib_two_view")}
        without = _tracks_only(c, p.split("__"))
        if not tabs and not recs:
            rows.append([p, status_cell({"status": NO_IMAGES, "reason": no_images_reason(without, "to match")})
                         if without else f'<span class="notrun">{NOT_RUN}</span>', "", "", ""])
        for name, df in tabs.items():
            n = "unreadable" if df is None else len(df)
            score = df["score"].mean() if df is not None and "score" in df and len(df) else None
            rows.append([p, html.escape(name), n, score, "table"])
        for name, rec in recs.items():
            fl = {k: v for k, v in flat(rec or {}).items() if k not in ("status", "reason")}
            summary = "; ".join(f"{k}={fmt(v)}" for k, v in list(fl.items())[:8])
            rows.append([p, html.escape(name), "", "", status_cell(rec) + (" " + html.escape(summary) if summary else "")])
    if not rows:
        rows = [["–", f'<span class="notrun">{NOT_RUN}</span>', "", "", ""]]
    figs = matches_figures(c)
    return ('<section id="matching"><h2>Matching</h2>'
            + html_table("matching-table", ["pair", "file", "matches", "mean score", "record"], rows, raw={1, 4})
            + source_note(c["dir"] / "pairs/*/*.parquet", c["dir"] / "pairs/*/*.json") + figs + "</section>")


def calibration_section(c: dict) -> str:
    rows = []
    rc = c["recon_cameras"]
    for cam in c["cameras"]:
        g = c["gt"].get(cam, {})
        fg, kg = gt_focal_k(g)
        single = c["calib_single"].get(cam)
        if single is None and _tracks_only(c, [cam]):
            single = {"status": NO_IMAGES, "reason": no_images_reason([cam], "to calibrate from")}
        sources = [("single view", single)]
        for p, recs in c["pair_json"].items():
            if cam in p.split("__") and recs.get("calib_two_view") is not None:
                r = recs["calib_two_view"]
                sub = r.get(cam) if isinstance(r.get(cam), dict) else r.get("cameras", {}).get(cam) if isinstance(r.get("cameras"), dict) else None
                if sub is None:  # the calib stage's layout: f_a, k_a, params_a / f_b, ... (a < b in the pair id)
                    side = "a" if cam == p.split("__")[0] else "b"
                    sub = {"f": r.get(f"f_{side}"), "k": r.get(f"k_{side}"), "params": r.get(f"params_{side}")}
                sources.append((f"two view {p}", (sub or {}) | {"status": r.get("status", "ok"), "reason": r.get("reason", "")}))
        if rc is not None and cam in set(rc.camera):
            r = rc[rc.camera == cam].iloc[0]
            sources.append(("reconstruction", {"f": float(r.params[0]), "k": float(r.params[3]) if len(r.params) > 3 else None}))
        for label, rec in sources:
            f, k = calib_fk(rec or {})
            ferr = focal_error_pct(f, fg)
            rows.append([cam, label, status_cell(rec), f, k, fg, kg, ferr])
    if not rows:
        rows = [["–", "–", f'<span class="notrun">{NOT_RUN}</span>', None, None, None, None, None]]
    figs = single_view_figures(c) + undistortion_figures(c)
    return ('<section id="calibration"><h2>Calibration</h2>'
            + html_table("calibration-table", ["camera", "method", "status", "f (px)", "k", "GT f (px)", "GT k", "f error (%)"],
                         rows, gt_cols={"GT f (px)", "GT k", "f error (%)"}, raw={2})
            + source_note(c["dir"] / "cams/*/calib_single.json", c["dir"] / "pairs/*/calib_two_view.json",
                          c["dir"] / "reconstruction/cameras.parquet")
            + figs + "</section>")


def sync_section(c: dict) -> str:
    gts = gt_sync(c["gt"], c["info"].get("reference"))
    rows, figs = [], []
    ds_sync = json_or_none(c["dir"] / "sync.json") or {}
    accepted = list(ds_sync.get("pairs_accepted_by_cycles") or [])
    for p in c["pairs"]:
        rec = c["pair_json"].get(p, {}).get("sync")
        if rec is not None and p in accepted and isinstance(rec.get("candidate"), dict):
            # an ambiguous pair whose candidate the joint solve accepted by cycle consistency
            why = ((ds_sync.get("candidates") or {}).get(p) or {}).get("reason", "")
            rec = rec | rec["candidate"] | {"reason": f"candidate accepted by cycle consistency: {why}; pair: {rec.get('reason', '')}"}
        a, b = p.split("__")
        g_ratio, g_off = pair_sync_truth(gts, a, b)
        if rec is None:
            rows.append([p, f'<span class="notrun">{NOT_RUN}</span>', None, None, None, g_ratio, g_off, None])
            continue
        alpha, beta = rec.get("alpha_b", rec.get("alpha")), rec.get("beta_b", rec.get("beta"))
        err = beta_error_s(beta, g_off)
        rows.append([p, status_cell(rec), alpha, beta, rec.get("score"), g_ratio, g_off, err])
        cv = score_curve(rec)
        if cv:
            figs.append(svg_curve(cv[0], cv[1], f"{p} sync score ({cv[2]}) from pairs/{p}/sync.json",
                                  mark=beta if isinstance(beta, (int, float)) else None, gt=g_off))
    if not rows:
        rows = [["–", f'<span class="notrun">{NOT_RUN}</span>', None, None, None, None, None, None]]
    return ('<section id="sync"><h2>Synchronisation</h2>'
            + html_table("sync-table", ["pair", "status", "alpha_b (s/frame)", "beta_b (s)", "score", "GT alpha_b (s/frame)", "GT beta_b (s)", "beta error (s)"],
                         rows, gt_cols={"GT alpha_b (s/frame)", "GT beta_b (s)", "beta error (s)"}, raw={1})
            + (f"<p>Candidate edges (ambiguous pairs) accepted by cycle consistency: {html.escape(', '.join(accepted))} "
               f"(within {ds_sync.get('cycle_tol_frames')} frames around triangles of pairs, results/…/sync.json).</p>"
               if accepted else "")
            + source_note(c["dir"] / "pairs/*/sync.json", c["gt_dir"] and Path(c["gt_dir"]) / "cameras.json")
            + "".join(figs) + "</section>")


def reconstruction_section(c: dict) -> str:
    rows = []
    runs = dict(c["variants"])
    if c["recon_metrics"] is not None or (c["dir"] / "reconstruction").is_dir():
        runs = {"reconstruction (recommended)": c["recon_metrics"]} | runs
    for name, m in runs.items():
        m = m or {}
        g = m.get("ground_truth") or {}
        rows.append([html.escape(name), status_cell(m if m else None), overall_error(m, "e_cp", "mean"), overall_error(m, "e_traj", "median"),
                     stat(g.get("rotation_error_deg")), stat(g.get("translation_direction_error_deg")),
                     stat(g.get("focal_error_pct")), stat(g.get("sync_error_s")),
                     stat(g.get("trajectory_3d_error"), "median"), stat(g.get("static_3d_error"), "median")])
    if not rows:
        rows = [[f'<span class="notrun">{NOT_RUN}</span>', "", None, None, None, None, None, None, None, None]]
    gtc = ["GT rotation error (°)", "GT translation dir. error (°)", "GT focal error (%)", "GT sync error (s)",
           "GT trajectory 3D error (median)", "GT static 3D error (median)"]
    cam_rows = []
    m = c["recon_metrics"] or {}
    for cam in c["cameras"]:
        if not m:
            break
        g = ((m.get("ground_truth") or {}).get("cameras") or {}).get(cam, {})
        cam_rows.append([cam, stat((m.get("e_cp") or {}).get(cam) if isinstance(m.get("e_cp"), dict) else None, "mean"),
                         stat((m.get("e_traj") or {}).get(cam) if isinstance(m.get("e_traj"), dict) else None, "median"),
                         stat(g.get("focal_error_pct")), stat(g.get("k_error")), stat(g.get("sync_error_s"))])
    per_cam = ("<h3>Recommended reconstruction per camera</h3>" + html_table(
        "reconstruction-cameras-table", ["camera", "e_cp mean (px)", "e_traj median (px)", "GT focal error (%)", "GT k error",
                                         "GT sync error (s)"], cam_rows,
        gt_cols={"GT focal error (%)", "GT k error", "GT sync error (s)"})) if cam_rows else ""
    return ('<section id="reconstruction"><h2>Reconstruction</h2>'
            + html_table("reconstruction-table", ["variant", "status", "e_cp mean (px)", "e_traj median (px)", *gtc], rows,
                         gt_cols=set(gtc), raw={0, 1})
            + per_cam
            + source_note(c["dir"] / "reconstruction/metrics.json", c["dir"] / "variants/*/metrics.json") + "</section>")
