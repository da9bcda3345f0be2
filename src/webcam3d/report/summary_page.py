"""The index of all datasets: results/all_datasets/index.html, one row per dataset with its
facts, the status of each stage, the key reconstruction numbers and a link to its report."""

from __future__ import annotations

import html
from pathlib import Path

import pandas as pd

from webcam3d.report.collect import collect, overall_error
from webcam3d.report.html import NOT_RUN, fmt, html_table, page, source_note


def stage_status(c: dict) -> dict[str, str]:
    """One word per stage for the summary page: ok / failed / unreliable / not run / partial."""
    def agg(recs):
        recs = list(recs)
        present = [r for r in recs if r is not None]
        if not present:
            return NOT_RUN
        sts = {str(r.get("status", "ok")) for r in present}
        s = "failed" if "failed" in sts else "unreliable" if "unreliable" in sts else "ok"
        return s if len(present) == len(recs) else f"{s} ({len(present)}/{len(recs)})"

    summary = c["dir"] / "matching.parquet"
    if summary.is_file():
        t = pd.read_parquet(summary)
        rank = {"ok": 0, "unreliable": 1, "failed": 2}
        best = {p: min(g.status, key=lambda s: rank.get(s, 3)) for p, g in t.groupby("pair")}
        matching = [{"status": best[p]} if p in best else None for p in c["pairs"]]
    else:
        matching = [{"status": "ok"} if any(c["pair_tables"].get(p, {})) else None for p in c["pairs"]]
    return {
        "frames": agg(c["camera_info"].values()),
        "calibration": agg(c["calib_single"].values()),
        "matching": agg(matching),
        "sync": agg(c["pair_json"].get(p, {}).get("sync") for p in c["pairs"]),
        "reconstruction": agg([c["recon_metrics"]]),
    }


def summary_report(ds_dirs: list[str | Path], out_html: str | Path, gt_dirs: dict[str, str | None] | None = None) -> Path:
    """results/all_datasets/index.html: one row per dataset with facts, stage status, the
    key reconstruction numbers and a link to its report (relative path)."""
    out = Path(out_html)
    rows, srows = [], []
    for d in ds_dirs:
        d = Path(d)
        c = collect(d, (gt_dirs or {}).get(d.name))
        info, st = c["info"], stage_status(c)
        rel = Path("..") / d.name / "report.html"
        link = f'<a href="{html.escape(rel.as_posix())}">{html.escape(c["name"])}</a>'
        res = ", ".join(f"{w}x{h}" for w, h in (info.get("resolution") or {}).values())
        fps = ", ".join(fmt(v) for v in (info.get("fps") or {}).values())
        dur = max((info.get("duration") or {"-": None}).values(), key=lambda v: v or 0)
        rows.append([link, len(c["cameras"]), res, fps, ", ".join(info.get("object_kinds") or []) or "unknown",
                     info.get("objects"), dur, "yes" if c["gt"] else "no"])
        m = c["recon_metrics"] or {}
        cells = [f'<span class="{"notrun" if v == NOT_RUN else "status-" + v.split()[0]}">{html.escape(v)}</span>' for v in st.values()]
        srows.append([link, *cells, overall_error(m, "e_cp", "mean"), overall_error(m, "e_traj", "median")])
    body = ('<section id="datasets"><h2>Datasets</h2>'
            + html_table("datasets-table", ["dataset", "cameras", "resolution", "fps", "object kinds", "objects", "duration (s)", "ground truth"],
                         rows, raw={0}) + source_note("results/{ds}/dataset.json") + "</section>"
            + '<section id="stages"><h2>Stages and results</h2>'
            + html_table("stages-table", ["dataset", "frames", "calibration", "matching", "sync", "reconstruction", "e_cp mean (px)", "e_traj median (px)"],
                         srows, raw={0, 1, 2, 3, 4, 5})
            + source_note("results/{ds}/cams/*/camera.json", "calib_single.json", "pairs/*/", "reconstruction/metrics.json") + "</section>")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page("webcam3d: all datasets", f"{len(ds_dirs)} datasets; each name links to its report", body))
    return out
