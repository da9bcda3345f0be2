"""Single-view self-calibration against ground truth on every set that has one (issue 22).

    nice -n 10 env OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/single_view.py [--sets wildtrack,caliscope,pose2sim,twins]

One row per camera: the product's `calibrate_single_view` on the image the workflow would
calibrate from (WILDTRACK: the one frame; caliscope, pose2sim: the temporal median of 60 sampled
frames, as the frames stage makes it; twins: the workflow's background, results/<name>/cams/<cam>/background.png,
else the render's results/twins/<name>/background_cam*.png), against
- WILDTRACK: the OpenCV intrinsics per camera; caliscope: camera_array.toml (K of the stored,
  unrotated frames, OpenCV k1 k2 p1 p2 k3); pose2sim: Calib.qca.txt (focal and principal point in
  1/64 px, radial/tangential coefficients read as OpenCV's); twins: ground_truth/cameras.json.
- f_err: |f - f_true| / f_true with f_true = (fx + fy) / 2; ray_dist: mean angle (deg) between the
  rays of the estimated distortion (with the TRUE focal and principal point) and the true camera
  over a 32 x 32 grid (the issue's distortion figure).
Summary: cameras within 5 %, cameras marked ok with a focal error above 10 % (false confidence,
should be 0), seconds per image.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))
sys.path.insert(0, str(REPO / "benchmarks"))

from calibration import SHARED, _fmt, _ray_k, _read_opencv_intrinsics, distortion_angles, focal_err  # noqa: E402

from webcam3d import io  # noqa: E402
from webcam3d.calib import single_view as sv  # noqa: E402
from webcam3d.frames import FramesConf, sample_video  # noqa: E402

REAL = SHARED / "data" / "real"
CACHE = REPO / "results" / "benchmarks" / "single_view"
TWIN_NAMES = ["croatia", "newyork", "timesq", "aalshav", "branhot", "branpor", "rottpor", "texair", "lauwhav"]


def _median_background(video: Path, tag: str) -> np.ndarray:
    """The frames stage's background of a video (cached as PNG)."""
    path = CACHE / f"{tag}.png"
    if not path.is_file():
        _frames, bg, _info = sample_video(str(video), FramesConf(), progress=False)
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), bg)
    return cv2.imread(str(path), cv2.IMREAD_COLOR)


def wildtrack() -> list[tuple[str, np.ndarray, tuple]]:
    names = ["CVLab1", "CVLab2", "CVLab3", "CVLab4", "IDIAP1", "IDIAP2", "IDIAP3"]
    root = REAL / "wildtrack"
    return [(f"C{i}", cv2.imread(str(root / "images_or" / f"C{i}.jpg"), cv2.IMREAD_COLOR),
             ("opencv", *_read_opencv_intrinsics(root / "intrinsic" / f"intr_{n}.xml"))) for i, n in enumerate(names, 1)]


def caliscope() -> list[tuple[str, np.ndarray, tuple]]:
    root = REAL / "caliscope" / "4_cam_recording"
    cams = tomllib.loads((root / "camera_array.toml").read_text())["cameras"]
    out = []
    for k in sorted(cams, key=int):
        c = cams[k]
        img = _median_background(root / "calibration" / "extrinsic" / f"cam_{k}.mp4", f"caliscope_cam{k}")
        out.append((f"cam{k}", img, ("opencv", np.array(c["matrix"], float), np.array(c["distortions"], float))))
    return out


def pose2sim() -> list[tuple[str, np.ndarray, tuple]]:
    root = REAL / "pose2sim"
    out = []
    for cam in ET.parse(root / "calibration" / "Calib.qca.txt").getroot().iter("camera"):
        name, intr = cam.get("serial"), cam.find("intrinsic").attrib
        g = {k: float(v) for k, v in intr.items()}
        K = np.array([[g["focalLengthU"] / 64, 0, g["centerPointU"] / 64], [0, g["focalLengthV"] / 64, g["centerPointV"] / 64], [0, 0, 1]])
        d = np.array([g["radialDistortion1"], g["radialDistortion2"], g["tangentalDistortion1"], g["tangentalDistortion2"], g["radialDistortion3"]])
        img = _median_background(root / "videos" / f"{name}.mp4", f"pose2sim_{name}")
        out.append((name, img, ("opencv", K, d)))
    return out


def twins(twins_dir: Path, workflow_dir: Path) -> list[tuple[str, np.ndarray, tuple]]:
    out = []
    for name in TWIN_NAMES:
        d = twins_dir / name
        if not (d / "ground_truth" / "cameras.json").is_file():
            print(f"twin {name}: not generated in {twins_dir}, skipped")
            continue
        for cam, (c, _fps, _t0) in sorted(io.read_gt_cameras(d / "ground_truth").items()):
            bg = next((p for p in (workflow_dir / name / "cams" / cam / "background.png", d / f"background_{cam}.png") if p.is_file()), None)
            if bg is not None:
                out.append((f"{name}/{cam}", io.read_image(bg), ("division", c.intrinsics)))
    return out


def evaluate(set_name: str, items: list, conf: sv.SingleViewConf = sv.SingleViewConf()) -> list[dict]:
    rows = []
    for cam, img, gt in items:
        h, w = img.shape[:2]
        t0 = time.perf_counter()
        rec = sv.calibrate_single_view(img, conf)
        dt = time.perf_counter() - t0
        if gt[0] == "opencv":
            K, dist = gt[1], gt[2]
            f_true = (K[0, 0] + K[1, 1]) / 2
            ray = distortion_angles(rec["k_pix"], K, dist, w, h)[0] if np.isfinite(rec["k_pix"]) else float("nan")
        else:
            f_true, ray = gt[1].f, _ray_k(rec["k_pix"], gt[1])
        rows.append({"set": set_name, "cam": cam, "status": rec["status"], "f": rec["f"], "f_true": f_true,
                     "f_err": focal_err(rec["f"], f_true), "sd": 100 * rec["f_std"] / rec["f"] if np.isfinite(rec["f"]) else np.nan,
                     "ray": ray, "lines": rec["n_lines"], "arcs": rec["n_arcs"], "s": dt, "reason": rec["reason"]})
        r = rows[-1]
        print(f"{set_name:9} {cam:14} {r['status']:10} {_fmt(r['f'], 0):>6} {f_true:6.0f} {_fmt(r['f_err'], 1):>6} {_fmt(r['sd'], 1):>5} "
              f"{_fmt(r['ray']):>5} {r['arcs']:5d} {r['lines']:5d} {dt:5.1f}  {_short(r['reason'])}", flush=True)
    return rows


def _short(reason: str, n: int = 110) -> str:
    reason = re.sub(r"\s+", " ", reason)
    return reason if len(reason) <= n else reason[: n - 3] + "..."


def _counts(rs: list[dict]) -> tuple[int, int, int]:
    """(within 5 % whatever the status, ok within 5 %, ok above 10 %) of rows rs."""
    within = sum(1 for r in rs if np.isfinite(r["f_err"]) and r["f_err"] <= 5)
    ok5 = sum(1 for r in rs if r["status"] == "ok" and r["f_err"] <= 5)
    bad = sum(1 for r in rs if r["status"] == "ok" and not r["f_err"] <= 10)
    return within, ok5, bad


def summary(rows: list[dict]) -> None:
    print("\nsummary per set: within 5 % (any status) / ok within 5 % / ok above 10 % (false confidence) / cameras; median s")
    for s in dict.fromkeys(r["set"] for r in rows):
        rs = [r for r in rows if r["set"] == s]
        within, ok5, bad = _counts(rs)
        print(f"{s:9} {within:2d} / {ok5:2d} / {bad:2d} / {len(rs):2d}; {np.median([r['s'] for r in rs]):.1f} s")
    _, ok5, bad = _counts(rows)
    print(f"all      ok within 5 %: {ok5} of {len(rows)}; false confidence (ok, error > 10 %): {bad}; slowest {max(r['s'] for r in rows):.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default="wildtrack,caliscope,pose2sim,twins")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a SingleViewConf option other than its default, e.g. --set vp_lam_window=0 (repeatable)")
    ap.add_argument("--twins-dir", default=str(REPO / "results" / "twins"))
    ap.add_argument("--results-dir", default=str(REPO / "results"), help="twins: the workflow's backgrounds (<dir>/<twin>/cams/<cam>/background.png) "
                    "when present, else the rendered ones")
    args = ap.parse_args()
    loaders = {"wildtrack": wildtrack, "caliscope": caliscope, "pose2sim": pose2sim, "twins": lambda: twins(Path(args.twins_dir), Path(args.results_dir))}
    print(f"{'set':9} {'cam':14} {'status':10} {'f':>6} {'f_true':>6} {'f_err%':>6} {'sd%':>5} {'ray':>5} {'arcs':>5} {'lines':>5} {'s':>5}  reason")
    conf = sv.SingleViewConf(**{k: type(getattr(sv.SingleViewConf(), k))(v) for k, v in (kv.split("=", 1) for kv in args.set)})
    rows = []
    for s in args.sets.split(","):
        rows += evaluate(s, loaders[s](), conf)
    summary(rows)


if __name__ == "__main__":
    main()
