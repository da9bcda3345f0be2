"""The figures of a dataset's report page, drawn from the workflow files: match lines
between backgrounds, undistorted backgrounds, sync score curves (inline SVG), the 3D view
(cameras, static points, trajectories on a <canvas>, drawn by inline JS: drag to rotate,
wheel to zoom) and every stage's own PNG figure (embedded with its path as caption)."""

from __future__ import annotations

import html
import json

import cv2
import numpy as np

from webcam3d import geometry
from webcam3d.camera import Intrinsics, Pose
from webcam3d.report.collect import calib_fk
from webcam3d.report.html import NOT_RUN, fmt, img_tag, source_note


def matches_figures(c: dict, max_lines: int = 150) -> str:
    """Per pair without a verification figure: the two backgrounds side by side with up to
    max_lines matches of its verified (else any) match table drawn between them."""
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
        out.append(img_tag(canvas, f"{p}: {len(sel)} of {len(df)} matches from pairs/{p}/{name}.parquet"))
    return "".join(out)


def undistort_image(img: np.ndarray, f: float, cx: float, cy: float, k: float) -> np.ndarray:
    """Resample a distorted image (SIMPLE_DIVISION params f, cx, cy, k) to the pinhole camera
    with the same f, cx, cy (COLMAP pixel convention: pixel centres at +0.5); pixels without a
    preimage are dark grey."""
    return geometry.undistort_image(img, k, (cx, cy), f, border=(40, 40, 40))


def single_view_figures(c: dict) -> str:
    """Per camera: the single-view calibration's figure (cams/<cam>/calib_single.png), when made."""
    out = []
    for cam in c["cameras"]:
        path = c["dir"] / "cams" / cam / "calib_single.png"
        if path.is_file():
            out.append(img_tag(path, f"{cam}: single view, line arcs coloured by vanishing point (left; red, green, blue: the "
                               "orthogonal directions of the focal) and the background undistorted with their distortion (right)"))
    return "".join(out)


def undistortion_figures(c: dict) -> str:
    """Per camera: its background and the background undistorted with the reconstruction's
    SIMPLE_DIVISION camera, else with an ok single-view calibration (centred principal point)."""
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
            f, k = calib_fk(c["calib_single"].get(cam) or {})
            if f and k is not None and (c["calib_single"][cam] or {}).get("status", "ok") == "ok":
                params, src = [f, img.shape[1] / 2, img.shape[0] / 2, k], f"cams/{cam}/calib_single.json"
        if params is None:
            continue
        und = undistort_image(img, *params)
        pair = np.hstack([img, und])
        out.append(img_tag(pair, f"{cam}: background (left) and undistorted with f={fmt(params[0])}, k={fmt(params[3])} from {src} (right)"))
    return "".join(out)


def score_curve(rec: dict) -> tuple[list[float], list[float], str] | None:
    """A score curve in a sync record: a dict with two equal-length numeric lists."""
    for key, v in (rec or {}).items():
        if isinstance(v, dict):
            lists = [(k, x) for k, x in v.items() if isinstance(x, list) and len(x) > 2 and all(isinstance(y, (int, float)) for y in x)]
            if len(lists) >= 2 and len(lists[0][1]) == len(lists[1][1]):
                return lists[0][1], lists[1][1], f"{key}: {lists[1][0]} vs {lists[0][0]}"
    return None


def svg_curve(xs: list[float], ys: list[float], label: str, mark: float | None = None, gt: float | None = None) -> str:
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
    axes = (f'<text x="{P}" y="{H - 8}" font-size="10">{fmt(x0)}</text><text x="{W - P - 30}" y="{H - 8}" font-size="10">{fmt(x1)}</text>'
            f'<text x="2" y="{P}" font-size="10">{fmt(y1)}</text><text x="2" y="{H - P}" font-size="10">{fmt(y0)}</text>')
    return (f'<figure><svg width="{W}" height="{H}" viewBox="0 0 {W} {H}" xmlns="http://www.w3.org/2000/svg">'
            f'<rect width="{W}" height="{H}" fill="#fbfcfd" stroke="#dde2e8"/>{"".join(lines)}{axes}</svg>'
            f"<figcaption>{html.escape(label)}</figcaption></figure>")


def scene_data(c: dict, max_points: int = 4000, max_traj: int = 6000) -> dict:
    """Cameras (centre + frustum corners), points and trajectories for the 3D view; the
    reconstruction when it exists, else the ground truth (labelled as such)."""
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
            + source_note(c["dir"] / "reconstruction", c["gt_dir"]) + "</section>")


def figures_section(c: dict) -> str:
    items = [img_tag(p, str(p.relative_to(c["dir"]))) for p in c["figures"]]
    bgs = [img_tag(c["dir"] / "cams" / cam / "background.png", f"cams/{cam}/background.png", max_side=480)
           for cam in c["cameras"] if (c["dir"] / "cams" / cam / "background.png").is_file()]
    return ('<section id="figures"><h2>Backgrounds and stage figures</h2>' + "".join(bgs)
            + ("".join(items) if items else '<p class="notrun">no stage figures yet</p>') + "</section>")
