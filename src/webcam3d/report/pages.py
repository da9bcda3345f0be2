"""Self-contained HTML reports: results/{ds}/report.html and results/all_datasets/index.html.

Open from disk with no network: CSS and JS inline, images embedded as base64 PNG, the 3D view
drawn on a <canvas> by inline JS (drag to rotate, wheel to zoom). Every number is read from a
workflow file (its path is shown under each table); a stage whose files do not exist shows
"not run", a stage that ran and failed shows its status and reason.

Files read (those that exist), relative to results/{ds}/:
    dataset.json, cams/{cam}/camera.json, cams/{cam}/background.png,
    cams/{cam}/calib_single.json, pairs/{a}__{b}/*.json (calib_two_view.json, sync.json, ...),
    pairs/{a}__{b}/*.parquet (match tables), variants/*/metrics.json,
    reconstruction/{metrics.json, cameras.parquet, trajectories.parquet, sparse/},
    any other *.png figure under results/{ds}/ (embedded with its path as caption),
    and the ground truth directory (cameras.json, objects.parquet) when known.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd

from webcam3d.camera import distort_normalized

NOT_RUN = "not run"


# ------------------------------------------------------------------ reading
def _json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _flat(d: Any, prefix: str = "", out: dict | None = None) -> dict:
    """Scalars of a nested JSON record as {"a.b": value}; short numeric lists joined."""
    out = {} if out is None else out
    if isinstance(d, dict):
        for k, v in d.items():
            _flat(v, f"{prefix}{k}.", out)
        return out
    key = prefix.rstrip(".")
    if isinstance(d, (int, float, str, bool)) or d is None:
        out[key] = d
    elif isinstance(d, list) and len(d) <= 9 and all(isinstance(v, (int, float)) for v in d):
        out[key] = ", ".join(_fmt(v) for v in d)
    elif isinstance(d, list):
        out[key] = f"[{len(d)} values]"
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            return "–"
        a = abs(v)
        return f"{v:.3g}" if a and (a < 1e-2 or a >= 1e5) else f"{v:.4g}" if a < 100 else f"{v:.1f}"
    return str(v)


def gt_cameras(gt_dir: Path | None) -> dict[str, dict]:
    if gt_dir is None:
        return {}
    return _json(Path(gt_dir) / "cameras.json") or {}


def gt_sync(gt: dict[str, dict], reference: str | None) -> dict[str, tuple[float, float]]:
    """Ground-truth (alpha, beta) per camera on the reference clock: frame j of camera i is at
    world time t0_i + j/fps_i, the reference clock is world time - t0_ref."""
    if not gt or reference not in gt:
        return {}
    t0r = gt[reference].get("t0", 0.0)
    return {c: (1.0 / r["fps"], r.get("t0", 0.0) - t0r) for c, r in gt.items() if r.get("fps")}


def _calib_fk(rec: dict) -> tuple[float | None, float | None]:
    """(f, k) from a calibration record, whatever the key layout (f/k, focal, params)."""
    if not rec:
        return None, None
    f = rec.get("f", rec.get("focal"))
    k = rec.get("k", rec.get("distortion"))
    if f is None and isinstance(rec.get("params"), list) and len(rec["params"]) >= 4:
        f, k = rec["params"][0], rec["params"][3]
    if f is None and isinstance(rec.get("intrinsics"), dict):
        return _calib_fk(rec["intrinsics"])
    return (f if isinstance(f, (int, float)) else None), (k if isinstance(k, (int, float)) else None)


def collect(ds_dir: str | Path, gt_dir: str | Path | None = None) -> dict:
    """Everything the report shows, read from the files of one results/{ds}/ directory."""
    d = Path(ds_dir)
    info = _json(d / "dataset.json") or {}
    cams = info.get("cameras") or sorted(p.name for p in (d / "cams").glob("*") if p.is_dir())
    pairs = info.get("pairs") or sorted(p.name for p in (d / "pairs").glob("*__*") if p.is_dir())
    if gt_dir is None and info.get("ground_truth"):
        gt_dir = info["ground_truth"]
    gt = gt_cameras(Path(gt_dir)) if gt_dir else {}
    out: dict[str, Any] = {"dir": d, "name": info.get("dataset", d.name), "info": info, "cameras": cams,
                           "pairs": pairs, "gt_dir": str(gt_dir) if gt_dir else None, "gt": gt}
    out["camera_info"] = {c: _json(d / "cams" / c / "camera.json") for c in cams}
    out["calib_single"] = {c: _json(d / "cams" / c / "calib_single.json") for c in cams}
    out["pair_json"] = {p: {f.stem: _json(f) for f in sorted((d / "pairs" / p).glob("*.json"))} for p in pairs}
    out["pair_tables"] = {}
    for p in pairs:
        tabs = {}
        for f in sorted((d / "pairs" / p).glob("*.parquet")):
            try:
                tabs[f.stem] = pd.read_parquet(f)
            except Exception:  # noqa: BLE001 - shown as unreadable
                tabs[f.stem] = None
        out["pair_tables"][p] = tabs
    out["variants"] = {v.name: _json(v / "metrics.json") for v in sorted((d / "variants").glob("*")) if v.is_dir()}
    rd = d / "reconstruction"
    out["recon_metrics"] = _json(rd / "metrics.json") if rd.is_dir() else None
    out["recon_cameras"] = pd.read_parquet(rd / "cameras.parquet") if (rd / "cameras.parquet").is_file() else None
    out["recon_traj"] = pd.read_parquet(rd / "trajectories.parquet") if (rd / "trajectories.parquet").is_file() else None
    out["recon_points"] = _sparse_points(rd / "sparse")
    out["gt_objects"] = None
    if gt_dir and (Path(gt_dir) / "objects.parquet").is_file():
        out["gt_objects"] = pd.read_parquet(Path(gt_dir) / "objects.parquet")
    out["figures"] = sorted(p for p in d.rglob("*.png") if p.name != "background.png" and "sparse" not in p.parts)
    return out


def _sparse_points(sparse: Path) -> np.ndarray | None:
    """[N x 6] xyz rgb from a COLMAP text model's points3D.txt (no pycolmap needed)."""
    f = sparse / "points3D.txt"
    if not f.is_file():
        return None
    rows = []
    for line in f.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        v = line.split()
        rows.append([float(x) for x in v[1:7]])
    return np.array(rows).reshape(-1, 6)


# ------------------------------------------------------------------ html pieces
CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#1d2430;background:#f6f7f9}
header{background:#1f3a5f;color:#fff;padding:16px 28px}header h1{margin:0;font-size:22px}
header p{margin:4px 0 0;opacity:.8;font-size:13px}
main{padding:12px 28px 40px;max-width:1320px}
section{background:#fff;border:1px solid #dde2e8;border-radius:8px;margin:16px 0;padding:12px 18px;overflow-x:auto}
h2{font-size:17px;margin:4px 0 10px;color:#1f3a5f}h3{font-size:14px;margin:12px 0 4px;color:#1f3a5f}
table{border-collapse:collapse;font-size:13px;margin:6px 0}
th,td{border:1px solid #dde2e8;padding:4px 8px;text-align:right;white-space:nowrap}
th{background:#eef2f6;text-align:center}td:first-child,th:first-child{text-align:left}
td.gt,th.gt{background:#f3f8ee}
.status-ok{color:#1b7a34;font-weight:600}.status-failed{color:#b3261e;font-weight:600}
.status-unreliable{color:#a15c00;font-weight:600}.notrun{color:#777;font-style:italic}
.src{font-size:11px;color:#667;margin:2px 0 8px}
figure{display:inline-block;margin:6px 10px 6px 0;vertical-align:top}
figure img{max-width:620px;max-height:360px;border:1px solid #dde2e8}
figcaption{font-size:11px;color:#556}
canvas{border:1px solid #dde2e8;background:#fbfcfd;cursor:grab}
.legend span{display:inline-block;margin-right:14px;font-size:12px}
a{color:#1f5fa8}
td:has(.reason){white-space:normal;max-width:360px;text-align:left}
"""


def _esc(v: Any) -> str:
    return html.escape(_fmt(v) if not isinstance(v, str) else v)


def _status_cell(rec: dict | None) -> str:
    if rec is None:
        return f'<span class="notrun">{NOT_RUN}</span>'
    st = str(rec.get("status", "ok"))
    reason = rec.get("reason") or ""
    return f'<span class="status-{html.escape(st)}">{html.escape(st)}</span>' + (f' <span class="reason">– {html.escape(str(reason))}</span>' if reason else "")


def _table(tid: str, cols: list[str], rows: list[list[Any]], gt_cols: set[str] = frozenset(), raw: set[int] = frozenset()) -> str:
    head = "".join(f'<th class="{"gt" if c in gt_cols else ""}">{html.escape(c)}</th>' for c in cols)
    body = []
    for r in rows:
        cells = []
        for i, (c, v) in enumerate(zip(cols, r)):
            cls = ' class="gt"' if c in gt_cols else ""
            cells.append(f"<td{cls}>{v if i in raw else _esc(v)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f'<table id="{tid}"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>'


def _png_b64(img: np.ndarray) -> str:
    ok, buf = cv2.imencode(".png", img)
    return base64.b64encode(buf.tobytes()).decode() if ok else ""


def _img_tag(img_or_path: np.ndarray | Path, caption: str, max_side: int = 900) -> str:
    if isinstance(img_or_path, Path):
        img = cv2.imread(str(img_or_path), cv2.IMREAD_COLOR)
        if img is None:
            return f'<figure><figcaption>{html.escape(caption)}: unreadable image</figcaption></figure>'
    else:
        img = img_or_path
    s = max(img.shape[:2])
    if s > max_side:
        img = cv2.resize(img, None, fx=max_side / s, fy=max_side / s, interpolation=cv2.INTER_AREA)
    return f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{_png_b64(img)}"><figcaption>{html.escape(caption)}</figcaption></figure>'


def _src(*paths: Any) -> str:
    ps = [str(p) for p in paths if p]
    return f'<p class="src">from {html.escape(", ".join(ps))}</p>' if ps else ""


# ------------------------------------------------------------------ sections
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
        extra.append("objects: " + html.escape(", ".join(info["object_kinds"])) + f" ({_fmt(info.get('objects'))}, {_fmt(info.get('objects_in_both'))} seen by all cameras)")
    return (
        '<section id="dataset"><h2>Dataset</h2>'
        + (f"<p>{'; '.join(extra)}</p>" if extra else "")
        + _table("dataset-table", ["camera", "resolution", "fps", "frames", "duration (s)", "reference", "GT fps", "GT t0 (s)"],
                 rows, gt_cols={"GT fps", "GT t0 (s)"}, raw={0} if not c["cameras"] else set())
        + _src(c["dir"] / "dataset.json", c["gt_dir"] and Path(c["gt_dir"]) / "cameras.json")
        + "</section>"
    )


def gt_match_errors(c: dict, pair: str, df) -> tuple[float | None, float | None]:
    """(median Sampson error in px, % of matches under 2 px) of a match table against the
    ground-truth cameras: undistort with the true intrinsics, Sampson distance to the true F."""
    from webcam3d.camera import fundamental_from_cameras, sampson_distance
    from webcam3d.io import camera_from_record

    a, b = pair.split("__")
    if df is None or not len(df) or a not in c["gt"] or b not in c["gt"]:
        return None, None
    try:
        ca, _, _ = camera_from_record(a, c["gt"][a])
        cb, _, _ = camera_from_record(b, c["gt"][b])
    except Exception:  # noqa: BLE001 - other models: no GT column
        return None, None
    xa = ca.intrinsics.undistort_pixels(df[["xa", "ya"]].to_numpy(float))
    xb = cb.intrinsics.undistort_pixels(df[["xb", "yb"]].to_numpy(float))
    e = sampson_distance(fundamental_from_cameras(ca, cb), xa, xb)
    return float(np.median(e)), float(np.mean(e < 2.0) * 100)


def matching_section(c: dict) -> str:
    summary = c["dir"] / "matching.parquet"
    if summary.is_file():
        t = pd.read_parquet(summary)
        rows = []
        for r in t.itertuples():
            df = c["pair_tables"].get(r.pair, {}).get(f"verified_{r.matcher}_{r.estimator}")
            med, frac = gt_match_errors(c, r.pair, df)
            ratio = r.verified / r.tentative * 100 if r.tentative else None
            rows.append([r.pair, r.matcher, r.estimator, r.tentative, r.verified, ratio,
                         _status_cell({"status": r.status, "reason": r.reason}), r.confidence, med, frac])
        return ('<section id="matching"><h2>Matching</h2>'
                + _table("matching-table", ["pair", "matcher", "estimator", "tentative", "verified", "inliers (%)", "status",
                                            "confidence", "GT Sampson median (px)", "GT-consistent (%)"], rows,
                         gt_cols={"GT Sampson median (px)", "GT-consistent (%)"}, raw={6})
                + _src(summary, c["dir"] / "pairs/*/verified_*.parquet", c["gt_dir"] and Path(c["gt_dir"]) / "cameras.json")
                + _matches_figures(c) + "</section>")
    rows = []
    for p in c["pairs"]:
        tabs = c["pair_tables"].get(p, {})
        recs = {k: v for k, v in c["pair_json"].get(p, {}).items() if k not in ("sync", "calib_two_view")}
        if not tabs and not recs:
            rows.append([p, f'<span class="notrun">{NOT_RUN}</span>', "", "", ""])
        for name, df in tabs.items():
            n = "unreadable" if df is None else len(df)
            score = df["score"].mean() if df is not None and "score" in df and len(df) else None
            rows.append([p, html.escape(name), n, score, "table"])
        for name, rec in recs.items():
            fl = {k: v for k, v in _flat(rec or {}).items() if k not in ("status", "reason")}
            summary = "; ".join(f"{k}={_fmt(v)}" for k, v in list(fl.items())[:8])
            rows.append([p, html.escape(name), "", "", _status_cell(rec) + (" " + html.escape(summary) if summary else "")])
    if not rows:
        rows = [["–", f'<span class="notrun">{NOT_RUN}</span>', "", "", ""]]
    figs = _matches_figures(c)
    return ('<section id="matching"><h2>Matching</h2>'
            + _table("matching-table", ["pair", "file", "matches", "mean score", "record"], rows, raw={1, 4})
            + _src(c["dir"] / "pairs/*/*.parquet", c["dir"] / "pairs/*/*.json") + figs + "</section>")


def _matches_figures(c: dict, max_lines: int = 150) -> str:
    out = []
    d = c["dir"]
    for p, tabs in c["pair_tables"].items():
        if any((d / "pairs" / p).glob("verified_*.png")):
            continue  # the verification stage drew its own figure (embedded under figures)
        a, b = p.split("__")
        ia, ib = (cv2.imread(str(d / "cams" / x / "background.png")) for x in (a, b))
        if ia is None or ib is None:
            continue
        best = None
        for name, df in tabs.items():
            if df is not None and {"xa", "ya", "xb", "yb"} <= set(df.columns) and len(df):
                if best is None or "verified" in name or "inlier" in name:
                    best = (name, df)
        if best is None:
            continue
        name, df = best
        h = max(ia.shape[0], ib.shape[0])
        canvas = np.zeros((h, ia.shape[1] + ib.shape[1], 3), np.uint8)
        canvas[: ia.shape[0], : ia.shape[1]] = ia
        canvas[: ib.shape[0], ia.shape[1]:] = ib
        sel = df.iloc[np.linspace(0, len(df) - 1, min(len(df), max_lines)).astype(int)]
        for k, r in enumerate(sel.itertuples()):
            col = tuple(int(x) for x in cv2.cvtColor(np.uint8([[[(k * 37) % 180, 220, 255]]]), cv2.COLOR_HSV2BGR)[0, 0])
            pa = (int(r.xa), int(r.ya))
            pb = (int(r.xb) + ia.shape[1], int(r.yb))
            cv2.line(canvas, pa, pb, col, 1, cv2.LINE_AA)
            cv2.circle(canvas, pa, 3, col, 1, cv2.LINE_AA)
            cv2.circle(canvas, pb, 3, col, 1, cv2.LINE_AA)
        out.append(_img_tag(canvas, f"{p}: {len(sel)} of {len(df)} matches from pairs/{p}/{name}.parquet"))
    return "".join(out)


def calibration_section(c: dict) -> str:
    rows = []
    rc = c["recon_cameras"]
    for cam in c["cameras"]:
        g = c["gt"].get(cam, {})
        fg, kg = (g["params"][0], g["params"][3]) if g.get("params") and len(g["params"]) >= 4 else (None, None)
        sources = [("single view", c["calib_single"].get(cam))]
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
            f, k = _calib_fk(rec or {})
            ferr = abs(f - fg) / fg * 100 if f is not None and fg else None
            rows.append([cam, label, _status_cell(rec), f, k, fg, kg, ferr])
    if not rows:
        rows = [["–", "–", f'<span class="notrun">{NOT_RUN}</span>', None, None, None, None, None]]
    figs = _undistortion_figures(c)
    return ('<section id="calibration"><h2>Calibration</h2>'
            + _table("calibration-table", ["camera", "method", "status", "f (px)", "k", "GT f (px)", "GT k", "f error (%)"],
                     rows, gt_cols={"GT f (px)", "GT k", "f error (%)"}, raw={2})
            + _src(c["dir"] / "cams/*/calib_single.json", c["dir"] / "pairs/*/calib_two_view.json",
                   c["dir"] / "reconstruction/cameras.parquet")
            + figs + "</section>")


def undistort_image(img: np.ndarray, f: float, cx: float, cy: float, k: float) -> np.ndarray:
    """Resample a distorted image to the pinhole camera with the same f, cx, cy
    (COLMAP pixel convention: pixel centres at +0.5)."""
    h, w = img.shape[:2]
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    xu = np.stack([(u - cx) / f, (v - cy) / f], axis=-1).reshape(-1, 2)
    xd = distort_normalized(xu, k).reshape(h, w, 2)
    mx = (xd[..., 0] * f + cx - 0.5).astype(np.float32)
    my = (xd[..., 1] * f + cy - 0.5).astype(np.float32)
    return cv2.remap(img, np.nan_to_num(mx, nan=-1), np.nan_to_num(my, nan=-1), cv2.INTER_LINEAR, borderValue=(40, 40, 40))


def _undistortion_figures(c: dict) -> str:
    rc = c["recon_cameras"]
    out = []
    for cam in c["cameras"]:
        bg = c["dir"] / "cams" / cam / "background.png"
        img = cv2.imread(str(bg)) if bg.is_file() else None
        if img is None:
            continue
        params, src = None, None
        if rc is not None and cam in set(rc.camera):
            r = rc[rc.camera == cam].iloc[0]
            if r.model == "SIMPLE_DIVISION":
                params, src = list(r.params), "reconstruction/cameras.parquet"
        if params is None:
            f, k = _calib_fk(c["calib_single"].get(cam) or {})
            if f and k is not None and (c["calib_single"][cam] or {}).get("status", "ok") == "ok":
                params, src = [f, img.shape[1] / 2, img.shape[0] / 2, k], f"cams/{cam}/calib_single.json"
        if params is None:
            continue
        und = undistort_image(img, *params)
        pair = np.hstack([img, und])
        out.append(_img_tag(pair, f"{cam}: background (left) and undistorted with f={_fmt(params[0])}, k={_fmt(params[3])} from {src} (right)"))
    return "".join(out)


def _curve(rec: dict) -> tuple[list[float], list[float], str] | None:
    """A score curve in a sync record: a dict with two equal-length numeric lists."""
    for key, v in (rec or {}).items():
        if isinstance(v, dict):
            lists = [(k, x) for k, x in v.items() if isinstance(x, list) and len(x) > 2 and all(isinstance(y, (int, float)) for y in x)]
            if len(lists) >= 2 and len(lists[0][1]) == len(lists[1][1]):
                return lists[0][1], lists[1][1], f"{key}: {lists[1][0]} vs {lists[0][0]}"
    return None


def _svg_curve(xs: list[float], ys: list[float], label: str, mark: float | None = None, gt: float | None = None) -> str:
    W, H, P = 520, 200, 34
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    ok = np.isfinite(xs) & np.isfinite(ys)
    xs, ys = xs[ok], ys[ok]
    if len(xs) < 2:
        return ""
    x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
    sx = lambda x: P + (x - x0) / ((x1 - x0) or 1) * (W - 2 * P)  # noqa: E731
    sy = lambda y: H - P - (y - y0) / ((y1 - y0) or 1) * (H - 2 * P)  # noqa: E731
    pts = " ".join(f"{sx(x):.1f},{sy(y):.1f}" for x, y in zip(xs, ys))
    lines = [f'<polyline fill="none" stroke="#1f5fa8" stroke-width="1.5" points="{pts}"/>']
    for n, (val, colr, name) in enumerate(((mark, "#b3261e", "estimate"), (gt, "#1b7a34", "ground truth"))):
        if val is not None and x0 <= val <= x1:
            lines.append(f'<line x1="{sx(val):.1f}" x2="{sx(val):.1f}" y1="{P}" y2="{H - P}" stroke="{colr}" stroke-dasharray="4 3"/>'
                         f'<text x="{sx(val) + 3:.1f}" y="{P + 10 + 12 * n}" font-size="10" fill="{colr}">{name}</text>')
    axes = (f'<text x="{P}" y="{H - 8}" font-size="10">{_fmt(x0)}</text><text x="{W - P - 30}" y="{H - 8}" font-size="10">{_fmt(x1)}</text>'
            f'<text x="2" y="{P}" font-size="10">{_fmt(y1)}</text><text x="2" y="{H - P}" font-size="10">{_fmt(y0)}</text>')
    return (f'<figure><svg width="{W}" height="{H}" viewBox="0 0 {W} {H}" xmlns="http://www.w3.org/2000/svg">'
            f'<rect width="{W}" height="{H}" fill="#fbfcfd" stroke="#dde2e8"/>{"".join(lines)}{axes}</svg>'
            f"<figcaption>{html.escape(label)}</figcaption></figure>")


def sync_section(c: dict) -> str:
    gts = gt_sync(c["gt"], c["info"].get("reference"))
    rows, figs = [], []
    ds_sync = _json(c["dir"] / "sync.json") or {}
    accepted = list(ds_sync.get("pairs_accepted_by_cycles") or [])
    for p in c["pairs"]:
        rec = c["pair_json"].get(p, {}).get("sync")
        if rec is not None and p in accepted and isinstance(rec.get("candidate"), dict):
            # an ambiguous pair whose candidate the joint solve accepted by cycle consistency
            why = ((ds_sync.get("candidates") or {}).get(p) or {}).get("reason", "")
            rec = rec | rec["candidate"] | {"reason": f"candidate accepted by cycle consistency: {why}; pair: {rec.get('reason', '')}"}
        a, b = p.split("__")
        ga, gb = gts.get(a), gts.get(b)
        # ground truth of b on a's clock: frame j of b at t = alpha_b * j + beta_b (s)
        g_ratio = gb[0] if ga and gb else None
        g_off = gb[1] - ga[1] if ga and gb else None
        if rec is None:
            rows.append([p, f'<span class="notrun">{NOT_RUN}</span>', None, None, None, g_ratio, g_off, None])
            continue
        alpha, beta = rec.get("alpha_b", rec.get("alpha")), rec.get("beta_b", rec.get("beta"))
        err = abs(beta - g_off) if isinstance(beta, (int, float)) and g_off is not None else None
        rows.append([p, _status_cell(rec), alpha, beta, rec.get("score"), g_ratio, g_off, err])
        cv = _curve(rec)
        if cv:
            figs.append(_svg_curve(cv[0], cv[1], f"{p} sync score ({cv[2]}) from pairs/{p}/sync.json",
                                   mark=beta if isinstance(beta, (int, float)) else None, gt=g_off))
    if not rows:
        rows = [["–", f'<span class="notrun">{NOT_RUN}</span>', None, None, None, None, None, None]]
    return ('<section id="sync"><h2>Synchronisation</h2>'
            + _table("sync-table", ["pair", "status", "alpha_b (s/frame)", "beta_b (s)", "score", "GT alpha_b (s/frame)", "GT beta_b (s)", "beta error (s)"],
                     rows, gt_cols={"GT alpha_b (s/frame)", "GT beta_b (s)", "beta error (s)"}, raw={1})
            + (f"<p>Candidate edges (ambiguous pairs) accepted by cycle consistency: {html.escape(', '.join(accepted))} "
               f"(within {ds_sync.get('cycle_tol_frames')} frames around triangles of pairs, results/…/sync.json).</p>"
               if accepted else "")
            + _src(c["dir"] / "pairs/*/sync.json", c["gt_dir"] and Path(c["gt_dir"]) / "cameras.json")
            + "".join(figs) + "</section>")


def _stat(v: Any, key: str = "mean") -> float | None:
    """A number from a metrics entry that is either a number or {mean, median, n}."""
    if isinstance(v, dict):
        v = v.get(key)
    return v if isinstance(v, (int, float)) else None


def overall_error(m: dict, name: str, key: str) -> float | None:
    """Overall e_cp/e_traj of a metrics record: its `all` entry, else the mean over cameras."""
    v = m.get(name)
    if not isinstance(v, dict):
        return _stat(v)
    if "all" in v:
        return _stat(v["all"], key)
    vals = [x for x in (_stat(x, key) for x in v.values()) if x is not None]
    return float(np.mean(vals)) if vals else None


def reconstruction_section(c: dict) -> str:
    rows = []
    runs = dict(c["variants"])
    if c["recon_metrics"] is not None or (c["dir"] / "reconstruction").is_dir():
        runs = {"reconstruction (recommended)": c["recon_metrics"]} | runs
    for name, m in runs.items():
        m = m or {}
        g = m.get("ground_truth") or {}
        rows.append([html.escape(name), _status_cell(m if m else None), overall_error(m, "e_cp", "mean"), overall_error(m, "e_traj", "median"),
                     _stat(g.get("rotation_error_deg")), _stat(g.get("translation_direction_error_deg")),
                     _stat(g.get("focal_error_pct")), _stat(g.get("sync_error_s")),
                     _stat(g.get("trajectory_3d_error"), "median"), _stat(g.get("static_3d_error"), "median")])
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
        cam_rows.append([cam, _stat((m.get("e_cp") or {}).get(cam) if isinstance(m.get("e_cp"), dict) else None, "mean"),
                         _stat((m.get("e_traj") or {}).get(cam) if isinstance(m.get("e_traj"), dict) else None, "median"),
                         _stat(g.get("focal_error_pct")), _stat(g.get("k_error")), _stat(g.get("sync_error_s"))])
    per_cam = ("<h3>Recommended reconstruction per camera</h3>" + _table(
        "reconstruction-cameras-table", ["camera", "e_cp mean (px)", "e_traj median (px)", "GT focal error (%)", "GT k error",
                                         "GT sync error (s)"], cam_rows,
        gt_cols={"GT focal error (%)", "GT k error", "GT sync error (s)"})) if cam_rows else ""
    return ('<section id="reconstruction"><h2>Reconstruction</h2>'
            + _table("reconstruction-table", ["variant", "status", "e_cp mean (px)", "e_traj median (px)", *gtc], rows,
                     gt_cols=set(gtc), raw={0, 1})
            + per_cam
            + _src(c["dir"] / "reconstruction/metrics.json", c["dir"] / "variants/*/metrics.json") + "</section>")


def scene_data(c: dict, max_points: int = 4000, max_traj: int = 6000) -> dict:
    """Cameras (centre + frustum corners), points and trajectories for the 3D view; the
    reconstruction when it exists, else the ground truth (labelled as such)."""
    from webcam3d.camera import Intrinsics, Pose

    cams, source = [], None
    if c["recon_cameras"] is not None:
        source = "reconstruction"
        recs = [(r.camera, r.model, list(r.params), int(r.width), int(r.height),
                 [r.qw, r.qx, r.qy, r.qz], [r.tx, r.ty, r.tz]) for r in c["recon_cameras"].itertuples()]
    elif c["gt"]:
        source = "ground truth"
        recs = [(n, g.get("model", "SIMPLE_DIVISION"), g["params"], g["width"], g["height"],
                 [g["cam_from_world"][k] for k in ("qw", "qx", "qy", "qz")], [g["cam_from_world"][k] for k in ("tx", "ty", "tz")])
                for n, g in c["gt"].items()]
    else:
        recs = []
    for name, model, params, w, h, q, t in recs:
        pose = Pose.from_quat_wxyz(q, t)
        if model == "SIMPLE_DIVISION":
            intr = Intrinsics(w, h, *params[:4])
            xu = intr.pixels_to_normalized(np.array([[0, 0], [w, 0], [w, h], [0, h]], float))
        else:
            f = params[0]
            xu = (np.array([[0, 0], [w, 0], [w, h], [0, h]], float) - [w / 2, h / 2]) / f
        cams.append({"name": name, "centre": pose.centre.tolist(),
                     "rays": pose.inverse().transform(np.column_stack([xu, np.ones(4)])).tolist(),
                     "axis_from": pose.centre.tolist()})
    pts = c["recon_points"]
    points = [] if pts is None else pts[:: max(1, len(pts) // max_points)].round(4).tolist()
    traj_src, tr = None, None
    if c["recon_traj"] is not None:
        traj_src, tr = "reconstruction", c["recon_traj"]
    elif c["gt_objects"] is not None:
        traj_src, tr = "ground truth", c["gt_objects"]
    trajs = []
    if tr is not None and len(tr):
        step = max(1, len(tr) // max_traj)
        for oid, g in tr.sort_values(["object_id", "t"]).groupby("object_id"):
            xyz = g[["x", "y", "z"]].to_numpy()[::step]
            if len(xyz) > 1:
                trajs.append({"id": int(oid), "xyz": xyz.round(4).tolist()})
    return {"cameras": cams, "camera_source": source, "points": points, "trajectories": trajs, "trajectory_source": traj_src}


VIEW_JS = r"""
(function(){
const S = JSON.parse(document.getElementById('scene-data').textContent);
const cv = document.getElementById('view3d'), g = cv.getContext('2d');
let all = [];
S.cameras.forEach(c => { all.push(c.centre); c.rays.forEach(r => all.push(r)); });
S.points.forEach(p => all.push(p)); S.trajectories.forEach(t => t.xyz.forEach(p => all.push(p)));
if (!all.length) { g.fillText('nothing to show (no cameras, points or trajectories yet)', 20, 30); cv.dataset.drawn = 'empty'; return; }
const ctr = [0,1,2].map(i => all.reduce((s,p) => s + p[i], 0) / all.length);
let rad = Math.max(...all.map(p => Math.hypot(p[0]-ctr[0], p[1]-ctr[1], p[2]-ctr[2]))) || 1;
let scale = 1;
S.cameras.forEach(c => { const d = Math.hypot(...c.centre.map((v,i)=>v-ctr[i])); c.size = 0.12*rad;
  c.corners = c.rays.map(r => r.map((v,i) => c.centre[i] + (v - c.centre[i]) * c.size)); });
let yaw = 0.6, pitch = 0.5, drag = null;
function proj(p){ const x=p[0]-ctr[0], y=p[1]-ctr[1], z=p[2]-ctr[2];
  const cy=Math.cos(yaw), sy=Math.sin(yaw), cp=Math.cos(pitch), sp=Math.sin(pitch);
  const x1 = cy*x - sy*y, y1 = sy*x + cy*y; const y2 = cp*y1 - sp*z, z2 = sp*y1 + cp*z;
  const s = scale * 0.45 * Math.min(cv.width, cv.height) / rad;
  return [cv.width/2 + s*x1, cv.height/2 - s*z2, y2]; }
const hue = i => `hsl(${(i*137.5)%360},70%,45%)`;
function draw(){ g.clearRect(0,0,cv.width,cv.height);
  g.fillStyle='#888'; S.points.forEach(p => { const q = proj(p); g.fillStyle = p.length>5 ? `rgb(${p[3]},${p[4]},${p[5]})` : '#888'; g.fillRect(q[0]-1.5,q[1]-1.5,3,3); });
  S.trajectories.forEach((t,k) => { g.strokeStyle = hue(t.id); g.lineWidth = 1.6; g.beginPath();
    t.xyz.forEach((p,i) => { const q = proj(p); i ? g.lineTo(q[0],q[1]) : g.moveTo(q[0],q[1]); }); g.stroke(); });
  S.cameras.forEach((c,k) => { const o = proj(c.centre), cs = c.corners.map(proj); g.strokeStyle = '#1f3a5f'; g.lineWidth = 1.2;
    g.beginPath(); cs.forEach(q => { g.moveTo(o[0],o[1]); g.lineTo(q[0],q[1]); });
    cs.forEach((q,i) => { const n = cs[(i+1)%4]; g.moveTo(q[0],q[1]); g.lineTo(n[0],n[1]); }); g.stroke();
    g.fillStyle = '#1f3a5f'; g.font = '12px sans-serif'; g.fillText(c.name, o[0]+4, o[1]-4); });
  g.fillStyle='#555'; g.font='11px sans-serif'; g.fillText('drag to rotate, wheel to zoom', 8, cv.height-8);
  cv.dataset.drawn = `${S.cameras.length} cameras, ${S.points.length} points, ${S.trajectories.length} trajectories`; }
cv.addEventListener('mousedown', e => { drag = [e.clientX, e.clientY]; });
window.addEventListener('mouseup', () => { drag = null; });
window.addEventListener('mousemove', e => { if (!drag) return; yaw += (e.clientX-drag[0])*0.01; pitch += (e.clientY-drag[1])*0.01;
  pitch = Math.max(-1.55, Math.min(1.55, pitch)); drag = [e.clientX, e.clientY]; draw(); });
cv.addEventListener('wheel', e => { e.preventDefault(); scale *= e.deltaY < 0 ? 1.1 : 1/1.1; draw(); }, {passive:false});
draw();
})();
"""


def view_section(c: dict) -> str:
    sd = scene_data(c)
    legend = []
    legend.append(f"<span>cameras: {len(sd['cameras'])} ({sd['camera_source'] or NOT_RUN})</span>")
    legend.append(f"<span>static points: {len(sd['points'])}{'' if c['recon_points'] is not None else ' (' + NOT_RUN + ')'}</span>")
    legend.append(f"<span>trajectories: {len(sd['trajectories'])} ({sd['trajectory_source'] or NOT_RUN})</span>")
    data = json.dumps(sd).replace("</", "<\\/")
    return ('<section id="scene3d"><h2>3D view</h2><p class="legend">' + "".join(legend) + "</p>"
            '<canvas id="view3d" width="900" height="560"></canvas>'
            f'<script type="application/json" id="scene-data">{data}</script><script>{VIEW_JS}</script>'
            + _src(c["dir"] / "reconstruction", c["gt_dir"]) + "</section>")


def figures_section(c: dict) -> str:
    items = [_img_tag(p, str(p.relative_to(c["dir"]))) for p in c["figures"]]
    bgs = [_img_tag(c["dir"] / "cams" / cam / "background.png", f"cams/{cam}/background.png", max_side=480)
           for cam in c["cameras"] if (c["dir"] / "cams" / cam / "background.png").is_file()]
    return ('<section id="figures"><h2>Backgrounds and stage figures</h2>' + "".join(bgs)
            + ("".join(items) if items else '<p class="notrun">no stage figures yet</p>') + "</section>")


def _page(title: str, subtitle: str, body: str) -> str:
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{CSS}</style></head><body><header><h1>{html.escape(title)}</h1><p>{subtitle}</p></header>"
            f"<main>{body}</main></body></html>\n")


def dataset_report(ds_dir: str | Path, out_html: str | Path, name: str | None = None,
                   gt_dir: str | Path | None = None) -> Path:
    """Write the self-contained report of one results/{ds}/ directory; returns out_html."""
    c = collect(ds_dir, gt_dir)
    title = f"webcam3d report: {name or c['name']}"
    sub = (f"{len(c['cameras'])} cameras, {len(c['pairs'])} pairs"
           + (f"; ground truth from {html.escape(c['gt_dir'])}" if c["gt_dir"] else "; no ground truth"))
    body = "".join([dataset_section(c), matching_section(c), calibration_section(c), sync_section(c),
                    reconstruction_section(c), view_section(c), figures_section(c)])
    out = Path(out_html)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(_page(title, sub, body))
    return out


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
        fps = ", ".join(_fmt(v) for v in (info.get("fps") or {}).values())
        dur = max((info.get("duration") or {"-": None}).values(), key=lambda v: v or 0)
        rows.append([link, len(c["cameras"]), res, fps, ", ".join(info.get("object_kinds") or []) or "unknown",
                     info.get("objects"), dur, "yes" if c["gt"] else "no"])
        m = c["recon_metrics"] or {}
        cells = [f'<span class="{"notrun" if v == NOT_RUN else "status-" + v.split()[0]}">{html.escape(v)}</span>' for v in st.values()]
        srows.append([link, *cells, overall_error(m, "e_cp", "mean"), overall_error(m, "e_traj", "median")])
    body = ('<section id="datasets"><h2>Datasets</h2>'
            + _table("datasets-table", ["dataset", "cameras", "resolution", "fps", "object kinds", "objects", "duration (s)", "ground truth"],
                     rows, raw={0}) + _src("results/{ds}/dataset.json") + "</section>"
            + '<section id="stages"><h2>Stages and results</h2>'
            + _table("stages-table", ["dataset", "frames", "calibration", "matching", "sync", "reconstruction", "e_cp mean (px)", "e_traj median (px)"],
                     srows, raw={0, 1, 2, 3, 4, 5})
            + _src("results/{ds}/cams/*/camera.json", "calib_single.json", "pairs/*/", "reconstruction/metrics.json") + "</section>")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(_page("webcam3d: all datasets", f"{len(ds_dirs)} datasets; each name links to its report", body))
    return out
