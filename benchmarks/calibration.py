"""Calibration benchmark (issue 5): single-view and two-view self-calibration against ground truth.

    nice -n 10 env OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/calibration.py [--twins] [--wildtrack] [--speed] [--posedness]
        [--twins-dir /work/main/results/twins] [--twin-matcher learned] [--only croatia,timesq] [--matcher learned]

(no flag: speed, twins, WILDTRACK). Prints
- twins: per camera of every generated twin (results/twins/<name>), single-view and two-view
  focal error (%) and ray-angle errors (deg) against ground truth; matches are the workflow's
  verified matches when they exist, else our own SIFT matches on the twin backgrounds;
- WILDTRACK (../shared/data/real/wildtrack): two-view calibration per pair with enough
  matches (our SIFT matches) and single-view per camera, against the OpenCV intrinsics;
  distortion compared through the angle between undistorted rays over the image (OpenCV rays
  via cv2.undistortPoints);
- speed: one two-view calibration (median of 3) on a typical pair.
- posedness: per twin, from the ground-truth cameras, how well posed "both focals from F" is
  (webcam3d.calib.posedness); --write-expectations records the verdicts in
  benchmarks/twin_expectations.json, which the twins summary uses to leave out the twins
  meant to fail the two-view focal.
Own matches are cached in results/benchmarks/calibration/matches (per background version).

Ray angles (mean angle between the rays of two cameras through a 32 x 32 pixel grid):
- `ray_k` (twins) / `ray_dist` (WILDTRACK) isolate the distortion, the issue's figure: the camera
  (TRUE focal, TRUE principal point, estimated k_pix in 1/px^2, i.e. k = k_pix f_true^2) against
  the true camera, so only k differs;
- `ray_c` (twins): the same with the principal point (distortion centre) at the image centre, as
  the estimate assumes; above ray_k by the centred-model floor where the twin's principal point
  is off centre (croatia, newyork);
- `ray` / `ray_all`: the whole estimated camera (f, centre, k) against the true one (focal errors
  dominate).
Twins: `--results-dir /work/main/results` reads the workflow's verified matches and background
images (what the product calibrates from); without it, own matches on the twins' renders.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import xml.etree.ElementTree as ET
from itertools import combinations
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from webcam3d import io  # noqa: E402
from webcam3d.calib import single_view as sv  # noqa: E402
from webcam3d.calib import stage  # noqa: E402
from webcam3d.calib import two_view as tv  # noqa: E402
from webcam3d.camera import Intrinsics, ray_angle_error_deg  # noqa: E402

SHARED = next((p for p in (REPO.parent / "shared", REPO.parent.parent / "shared") if p.is_dir()), REPO.parent / "shared")
WILDTRACK = SHARED / "data" / "real" / "wildtrack"
TWINS_DIR = REPO / "results" / "twins"
RESULTS_DIR = REPO / "results"  # the workflow's per-dataset outputs (pairs/ verified matches, cams/ backgrounds)
STATIC_TWINS_DIR = REPO / "results" / "calib_twins"  # backgrounds + cameras only (--make-twins)
MATCH_CACHE = REPO / "results" / "benchmarks" / "calibration" / "matches"  # own twin matches, per background version
TWIN_NAMES = ["croatia", "newyork", "timesq", "aalshav", "branhot", "branpor", "rottpor", "texair", "lauwhav"]
MEANT_TO_FAIL_SINGLE = {"lauwhav"}


# ---------------------------------------------------------------- matching (benchmark-only)
_FEATURES: dict[int, tuple] = {}


def _sift(img: np.ndarray, n: int) -> tuple:
    key = id(img)
    if key not in _FEATURES:
        g = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        _FEATURES[key] = (img, *cv2.SIFT_create(nfeatures=n).detectAndCompute(g, None))
    return _FEATURES[key][1:]


def sift_matches(img_a: np.ndarray, img_b: np.ndarray, n: int = 8000, ratio: float = 0.8) -> tuple[np.ndarray, np.ndarray]:
    """Mutual-nearest SIFT matches with Lowe's ratio test; COLMAP pixel convention.
    Features are cached per image object."""
    ka, da = _sift(img_a, n)
    kb, db = _sift(img_b, n)
    if da is None or db is None or len(ka) < 2 or len(kb) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2))
    bf = cv2.BFMatcher(cv2.NORM_L2)
    ab = bf.knnMatch(da, db, k=2)
    ba = {m[0].queryIdx: m[0].trainIdx for m in bf.knnMatch(db, da, k=1) if m}
    pa, pb = [], []
    for m in ab:
        if len(m) == 2 and m[0].distance < ratio * m[1].distance and ba.get(m[0].trainIdx) == m[0].queryIdx:
            pa.append(ka[m[0].queryIdx].pt)
            pb.append(kb[m[0].trainIdx].pt)
    # OpenCV keypoints: pixel centre at integer coordinates -> COLMAP convention +0.5
    return np.asarray(pa, float).reshape(-1, 2) + 0.5, np.asarray(pb, float).reshape(-1, 2) + 0.5


_LEARNED: dict[int, list] = {}


def learned_matches(img_a: np.ndarray, img_b: np.ndarray, preset: str = "aliked+lightglue") -> tuple[np.ndarray, np.ndarray]:
    """ALIKED+LightGlue matches through webcam3d.matching (features cached per image)."""
    from webcam3d import matching

    conf = matching.CONFS[preset]
    for img in (img_a, img_b):
        if id(img) not in _LEARNED:
            _LEARNED[id(img)] = [img, matching.extract(img, conf)]
    m = matching.match_features(_LEARNED[id(img_a)][1], _LEARNED[id(img_b)][1], conf)
    return matching.matches_array(m)


# ---------------------------------------------------------------- errors
def focal_err(f_est: float, f_true: float) -> float:
    return 100.0 * abs(f_est - f_true) / f_true if np.isfinite(f_est) else float("nan")


def rays_opencv(K: np.ndarray, dist: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Unit rays [N x 3] of the OpenCV camera for COLMAP-convention pixels uv [N x 2]."""
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)  # default 5 iterations are too few here
    xn = cv2.undistortPoints((uv - 0.5).reshape(-1, 1, 2).astype(np.float64), K, dist, None, None, None, crit).reshape(-1, 2)
    back = cv2.projectPoints(np.column_stack([xn, np.ones(len(xn))]), np.zeros(3), np.zeros(3), K, dist)[0].reshape(-1, 2)
    xn[np.linalg.norm(back - (uv - 0.5), axis=1) > 0.01] = np.nan  # no convergence: no ray
    r = np.column_stack([xn, np.ones(len(xn))])
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def ray_angle_opencv(est: Intrinsics, K: np.ndarray, dist: np.ndarray, grid: int = 32) -> float:
    u = np.linspace(0.5, est.width - 0.5, grid)
    v = np.linspace(0.5, est.height - 0.5, grid)
    uv = np.stack(np.meshgrid(u, v), -1).reshape(-1, 2)
    ra, rb = est.rays(uv), rays_opencv(K, dist, uv)
    ok = np.isfinite(ra).all(1) & np.isfinite(rb).all(1)
    return float(np.degrees(np.arccos(np.clip(np.sum(ra[ok] * rb[ok], 1), -1, 1))).mean()) if ok.any() else float("nan")


def distortion_angles(k_pix: float, K: np.ndarray, dist: np.ndarray, w: int, h: int) -> tuple[float, float]:
    """(ray_dist, floor): ray angle of the estimated division k_pix with the true focal and
    principal point; and the best any one-parameter division model reaches there (grid)."""
    ft = (K[0, 0] + K[1, 1]) / 2
    cx, cy = K[0, 2] + 0.5, K[1, 2] + 0.5
    ang = lambda kp: ray_angle_opencv(Intrinsics(w, h, ft, cx, cy, kp * ft**2), K, dist)  # noqa: E731
    grid = np.linspace(-0.8, 0.2, 101) / ft**2
    floor = min(ang(k) for k in grid)
    return (ang(k_pix) if np.isfinite(k_pix) else float("nan")), floor


def _fmt(x, p=2):
    return "-" if x is None or not np.isfinite(x) else f"{x:.{p}f}"


# ---------------------------------------------------------------- WILDTRACK
def _read_opencv_intrinsics(path: Path) -> tuple[np.ndarray, np.ndarray]:
    root = ET.parse(path).getroot()
    K = np.array(root.find("camera_matrix/data").text.split(), float).reshape(3, 3)
    d = np.array(root.find("distortion_coefficients/data").text.split(), float)
    return K, d


def wildtrack(min_matches: int = 40, two_view: bool = True, matcher: str = "sift", only_pairs: set[str] | None = None) -> list[dict]:
    if not WILDTRACK.is_dir():
        print(f"WILDTRACK: skipped, {WILDTRACK} not found")
        return []
    names = {f"C{i}": n for i, n in enumerate(["CVLab1", "CVLab2", "CVLab3", "CVLab4", "IDIAP1", "IDIAP2", "IDIAP3"], 1)}
    imgs, gts = {}, {}
    for c, n in names.items():
        img = cv2.imread(str(WILDTRACK / "images_or" / f"{c}.jpg"), cv2.IMREAD_COLOR)
        imgs[c] = img
        gts[c] = _read_opencv_intrinsics(WILDTRACK / "intrinsic" / f"intr_{n}.xml")
    w, h = 1920, 1080
    rows = []
    print("\nWILDTRACK single-view (per camera; GT = OpenCV intrinsics, f_true = (fx + fy) / 2)")
    print("  ray_all: estimated camera vs OpenCV rays; ray_dist: estimated k with true f and principal point;")
    print("  floor: best one-parameter division model there (the OpenCV k1..k3 model is not a division model)")
    print(f"{'cam':4} {'status':10} {'f_est':>6} {'f_true':>6} {'f_err%':>6} {'k':>7} {'ray_all':>7} {'ray_dist':>8} {'floor':>5} {'lines':>5} {'conf':>5} {'sd%':>5}  reason")
    floors, singles = {}, {}
    for c in names:
        K, d = gts[c]
        ft = (K[0, 0] + K[1, 1]) / 2
        t0 = time.perf_counter()
        rec = sv.calibrate_single_view(imgs[c])
        dt = time.perf_counter() - t0
        ra = ray_angle_opencv(Intrinsics(w, h, *rec["params"]), K, d) if rec["params"] else float("nan")
        rd, floors[c] = distortion_angles(rec["k_pix"], K, d, w, h)
        print(f"{c:4} {rec['status']:10} {_fmt(rec['f'], 0):>6} {ft:6.0f} {_fmt(focal_err(rec['f'], ft), 1):>6} {_fmt(rec['k'], 3):>7} "
              f"{_fmt(ra):>7} {_fmt(rd):>8} {floors[c]:5.2f} {rec['n_lines']:5d} {rec['confidence']:5.2f} {_fmt(100 * rec['f_std'] / rec['f'], 1):>5}  {rec['reason']} ({dt:.1f} s)")
        singles[c] = rec
        rows.append({"set": "wildtrack", "kind": "single", "cam": c, "status": rec["status"], "f_err": focal_err(rec["f"], ft), "ray_all": ra, "ray_dist": rd})
    if not two_view:
        return rows
    print(f"\nWILDTRACK two-view ({matcher} matches, loose MAGSAC++ prefilter; pairs with >= {min_matches} prefiltered matches)")
    print("  rows: pure = both focals from F alone; product = calib_two_view.json with the single views as the workflow passes them")
    print(f"{'pair':6} {'row':7} {'match':>5} {'inl':>5} {'status':10} {'method a/b':34} {'f_a':>6} {'f_b':>6} {'err_a%':>6} {'err_b%':>6} {'rdist_a':>7} {'rdist_b':>7} {'ray_a':>6} {'ray_b':>6} {'rms':>5} {'s':>5}  reason")
    for a, b in combinations(names, 2):
        if only_pairs and f"{a}-{b}" not in only_pairs:
            continue
        cache = MATCH_CACHE / f"wildtrack_{a}__{b}_{matcher}.npz"
        if cache.is_file():
            z = np.load(cache)
            xa, xb = z["xa"], z["xb"]
        else:
            xa, xb = sift_matches(imgs[a], imgs[b]) if matcher == "sift" else learned_matches(imgs[a], imgs[b])
            cache.parent.mkdir(parents=True, exist_ok=True)
            np.savez(cache, xa=xa, xb=xb)
        keep = stage.prefilter(xa, xb, (w, h), (w, h))
        if keep.sum() < min_matches:
            print(f"{a}-{b:3} {int(keep.sum()):5d}  skipped: fewer than {min_matches} prefiltered {matcher} matches")
            continue
        lams = [singles[c]["lam"] if singles[c]["status"] == "ok" else None for c in (a, b)]  # as the workflow passes them
        rec = tv.calibrate_two_view(xa[keep], xb[keep], (w, h), (w, h), f_known_a=_anchor(singles[a]), f_known_b=_anchor(singles[b]),
                                    lam_single_a=lams[0], lam_single_b=lams[1],
                                    lam_lines_a=_lines_lam(singles[a]), lam_lines_b=_lines_lam(singles[b]))
        (Ka, da), (Kb, db) = gts[a], gts[b]
        fta, ftb = (Ka[0, 0] + Ka[1, 1]) / 2, (Kb[0, 0] + Kb[1, 1]) / 2
        pure = rec["pure"] or {"status": rec["status"], "reason": rec["reason"], "f_a": np.nan, "f_b": np.nan,
                               "k_pix_a": rec["k_pix_a"], "k_pix_b": rec["k_pix_b"]}
        for row, r in (("pure", pure), ("product", rec)):
            rda = distortion_angles(r["k_pix_a"], Ka, da, w, h)[0]
            rdb = distortion_angles(r["k_pix_b"], Kb, db, w, h)[0]
            raa = ray_angle_opencv(Intrinsics(w, h, r["f_a"], w / 2, h / 2, r["k_pix_a"] * r["f_a"] ** 2), Ka, da) if np.isfinite(r["f_a"]) else float("nan")
            rab = ray_angle_opencv(Intrinsics(w, h, r["f_b"], w / 2, h / 2, r["k_pix_b"] * r["f_b"] ** 2), Kb, db) if np.isfinite(r["f_b"]) else float("nan")
            meth = "two_view/two_view" if row == "pure" else f"{rec['focal_method_a']}/{rec['focal_method_b']}"
            print(f"{a}-{b:3} {row:7} {int(keep.sum()):5d} {rec['n_inliers']:5d} {r['status']:10} {meth:34} {_fmt(r['f_a'], 0):>6} {_fmt(r['f_b'], 0):>6} "
                  f"{_fmt(focal_err(r['f_a'], fta), 1):>6} {_fmt(focal_err(r['f_b'], ftb), 1):>6} {_fmt(rda):>7} {_fmt(rdb):>7} "
                  f"{_fmt(raa):>6} {_fmt(rab):>6} {_fmt(rec['rms_sampson_px']):>5} {rec['seconds']:5.1f}  {r['reason']}")
            rows.append({"set": "wildtrack", "kind": "two" if row == "pure" else "product", "pair": f"{a}-{b}", "status": r["status"],
                         "f_err": [focal_err(r["f_a"], fta), focal_err(r["f_b"], ftb)], "ray_dist": [rda, rdb]})
    return rows


# ---------------------------------------------------------------- twins
def make_static_twins(names: list[str], seed: int = 0) -> None:
    """Render only what calibration needs of each twin (noise-free background per camera and
    ground_truth/cameras.json) into results/calib_twins/<name>, much faster than full twins."""
    from webcam3d.synth import generate as g
    from webcam3d.synth.render import to_u8
    from webcam3d.synth.scene import render_static

    for name in names:
        t0 = time.perf_counter()
        spec = g.resolve_spec(name)
        world = g.build_world(spec, seed)
        out = STATIC_TWINS_DIR / name
        io.write_json({cam.name: io.camera_record(cam, fps, t) for cam, fps, t in world.cams}, out / "ground_truth" / "cameras.json")
        for cam, _fps, _t in world.cams:
            img, _depth, _rays = render_static(world.scene, cam, spec.supersample)
            io.write_image(to_u8(img[..., ::-1]), out / f"background_{cam.name}.png")
        print(f"rendered {name} backgrounds in {time.perf_counter() - t0:.0f} s")


def _twin_dir(name: str) -> Path | None:
    for d in (TWINS_DIR / name, STATIC_TWINS_DIR / name):
        if (d / "ground_truth" / "cameras.json").is_file():
            return d
    return None



TWIN_MATCHER = "sift"


def _twin_matches(name: str, a: str, b: str, img_a, img_b) -> tuple[np.ndarray, np.ndarray, str]:
    pair = RESULTS_DIR / name / "pairs" / f"{a}__{b}"
    for m in ("learned", "sift"):
        p = pair / f"verified_{m}_magsac.parquet"
        if p.is_file():
            try:
                xa, xb, src = stage.load_matches(p, p.with_suffix(".json"), pair / f"matches_{m}.parquet")
                return xa, xb, f"workflow {m} {src}"
            except io.InputError:
                pass
    cache = MATCH_CACHE / f"{name}_{a}__{b}_{TWIN_MATCHER}.npz"
    bg_time = max((p.stat().st_mtime for p in _background_paths(name, a) + _background_paths(name, b) if p.is_file()), default=0.0)
    if cache.is_file() and cache.stat().st_mtime > bg_time:
        z = np.load(cache)
        return z["xa"], z["xb"], f"own {TWIN_MATCHER} (cached)"
    xa, xb = sift_matches(img_a, img_b) if TWIN_MATCHER == "sift" else learned_matches(img_a, img_b)
    keep = stage.prefilter(xa, xb, img_a.shape[1::-1], img_b.shape[1::-1])
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, xa=xa[keep], xb=xb[keep])
    return xa[keep], xb[keep], f"own {TWIN_MATCHER}"


def twins(names: list[str] | None = None) -> list[dict]:
    rows = []
    names = names or TWIN_NAMES
    present = [n for n in names if _twin_dir(n) is not None]
    missing = [n for n in names if n not in present]
    if missing:
        print(f"twins not generated (run the synth rules first): {', '.join(missing)}")
    if not present:
        return rows
    print("\nTwins single-view (background of each camera); ray_k: estimated k_pix with the true focal and principal point")
    print(f"{'twin':8} {'cam':5} {'status':10} {'f_est':>7} {'f_true':>7} {'f_err%':>6} {'k_est':>7} {'k_true':>7} {'ray_k':>8} {'ray_all':>7}  reason")
    singles: dict[tuple[str, str], dict] = {}
    for name in present:
        gt = io.read_gt_cameras(_twin_dir(name) / "ground_truth")
        for cam, (c, _fps, _t0) in sorted(gt.items()):
            bg = _background(name, cam)
            if bg is None:
                print(f"{name:8} {cam:5} no background image")
                continue
            rec = sv.calibrate_single_view(bg)
            singles[(name, cam)] = rec
            ti = c.intrinsics
            rd = _ray_k(rec["k_pix"], ti)
            ra = ray_angle_error_deg(Intrinsics(ti.width, ti.height, *rec["params"]), ti) if rec["params"] else float("nan")
            print(f"{name:8} {cam:5} {rec['status']:10} {_fmt(rec['f'], 0):>7} {ti.f:7.0f} {_fmt(focal_err(rec['f'], ti.f), 1):>6} "
                  f"{_fmt(rec['k'], 3):>7} {ti.k:7.3f} {_fmt(rd):>8} {_fmt(ra):>7}  {rec['reason']}")
            rows.append({"set": name, "kind": "single", "cam": cam, "status": rec["status"], "f_err": focal_err(rec["f"], ti.f), "ray_dist": rd, "ray_all": ra})
    print("\nTwins two-view, one run per pair with the workflow's inputs (the single-view results above as anchors and distortion "
          "checks);\n  rows: 'pure' = both focals from F alone (calib_two_view.json 'pure'), 'product' = what calib_two_view.json "
          "reports (focal_method_a/b say where each focal comes from)")
    print("  ray_k: estimated k_pix with the TRUE focal and principal point (isolates the distortion; the issue's ray-angle figure);")
    print("  ray_c: the same with the principal point at the image centre (as the estimate assumes); ray: the whole estimated camera")
    print(f"{'twin':8} {'pair':10} {'row':8} {'matches':>7} {'inl':>5} {'status':10} {'method a/b':22} {'err_a%':>6} {'err_b%':>6} "
          f"{'ray_k_a':>7} {'ray_k_b':>7} {'ray_c_a':>7} {'ray_c_b':>7} {'ray_a':>6} {'ray_b':>6} {'s':>4}  source / reason")
    for name in present:
        gt = io.read_gt_cameras(_twin_dir(name) / "ground_truth")
        for a, b in combinations(sorted(gt), 2):
            ia, ib = gt[a][0].intrinsics, gt[b][0].intrinsics
            ba, bb = _background(name, a), _background(name, b)
            if ba is None or bb is None:
                continue
            xa, xb, src = _twin_matches(name, a, b, ba, bb)
            ax, ea0, eb0 = _exact_f_check(gt[a][0], gt[b][0])
            floor_a, floor_b = _centred_floor(ia), _centred_floor(ib)
            print(f"{name:8} {a + '-' + b:10} {'exact F':8}  true-F check: principal-axes distance {ax:.4f}, Bougnoux focal error "
                  f"with the exact F and centred principal points {_fmt(ea0, 1)} % / {_fmt(eb0, 1)} %; ray_c floor of a centred "
                  f"division model {floor_a:.3f} / {floor_b:.3f} deg")
            anchors = [_anchor(singles.get((name, c))) for c in (a, b)]
            lams = [singles[(name, c)]["lam"] if singles.get((name, c), {}).get("status") == "ok" else None for c in (a, b)]
            lines = [_lines_lam(singles.get((name, c))) for c in (a, b)]
            rec = tv.calibrate_two_view(xa, xb, (ia.width, ia.height), (ib.width, ib.height), f_known_a=anchors[0], f_known_b=anchors[1],
                                        lam_single_a=lams[0], lam_single_b=lams[1], lam_lines_a=lines[0], lam_lines_b=lines[1])
            pure = rec["pure"] or {"status": rec["status"], "reason": rec["reason"], "f_a": np.nan, "f_b": np.nan,
                                   "k_pix_a": rec["k_pix_a"], "k_pix_b": rec["k_pix_b"]}
            for row, r, meth in (("pure", pure, "two_view/two_view" if np.isfinite(pure["f_a"]) else "-"),
                                 ("product", rec, f"{rec['focal_method_a'] or '-'}/{rec['focal_method_b'] or '-'}")):
                ea, eb = focal_err(r["f_a"], ia.f), focal_err(r["f_b"], ib.f)
                rk = [_ray_k(kp, ti) for kp, ti in ((r["k_pix_a"], ia), (r["k_pix_b"], ib))]
                rc = [_ray_c(kp, ti) for kp, ti in ((r["k_pix_a"], ia), (r["k_pix_b"], ib))]
                ra = [ray_angle_error_deg(Intrinsics.centred(ti.width, ti.height, f, kp * f**2), ti) if np.isfinite(f) and np.isfinite(kp)
                      else float("nan") for f, kp, ti in ((r["f_a"], r["k_pix_a"], ia), (r["f_b"], r["k_pix_b"], ib))]
                print(f"{name:8} {a + '-' + b:10} {row:8} {len(xa):7d} {rec['n_inliers']:5d} {r['status']:10} {meth:22} {_fmt(ea, 1):>6} {_fmt(eb, 1):>6} "
                      f"{_fmt(rk[0]):>7} {_fmt(rk[1]):>7} {_fmt(rc[0]):>7} {_fmt(rc[1]):>7} {_fmt(ra[0]):>6} {_fmt(ra[1]):>6} {rec['seconds']:4.1f}  "
                      f"{src} / {r['reason']}")
                rows.append({"set": name, "kind": row, "pair": f"{a}-{b}", "status": r["status"], "f_err": [ea, eb], "ray_k": rk,
                             "ray_dist": rc, "ray_all": ra, "floor": [floor_a, floor_b]})
    _twin_summary(rows)
    return rows


def _ray_k(k_pix: float, ti: Intrinsics) -> float:
    """Ray angle (deg, mean over the image) of the estimated distortion k_pix (1/px^2) with the
    TRUE focal and principal point against the true camera: only k differs, so this measures
    the distortion estimate alone (the issue's "k error ... mean angle between undistorted rays")."""
    if not np.isfinite(k_pix):
        return float("nan")
    return ray_angle_error_deg(Intrinsics(ti.width, ti.height, ti.f, ti.cx, ti.cy, k_pix * ti.f**2), ti)


def _ray_c(k_pix: float, ti: Intrinsics) -> float:
    """As _ray_k but with the principal point (and so the distortion centre) at the image centre,
    as the estimate assumes: adds the off-centre floor of croatia / newyork."""
    if not np.isfinite(k_pix):
        return float("nan")
    return ray_angle_error_deg(Intrinsics.centred(ti.width, ti.height, ti.f, k_pix * ti.f**2), ti)


def _centred_floor(ti: Intrinsics) -> float:
    """Smallest ray_d any division model centred on the image centre reaches with the true
    focal (> 0 only when the true principal point is off centre)."""
    lam = ti.k * (max(ti.width, ti.height) / 2 / ti.f) ** 2
    grid = lam + np.linspace(-0.05, 0.05, 41)
    return min(ray_angle_error_deg(Intrinsics.centred(ti.width, ti.height, ti.f, g * (ti.f / (max(ti.width, ti.height) / 2)) ** 2), ti) for g in grid)


def _exact_f_check(ca, cb) -> tuple[float, float, float]:
    """Is the pair's geometry good for focals from F at all? Principal-axes distance (scaled
    units) and Bougnoux focal errors (%) from the exact F under the centred-principal-point
    assumption."""
    from webcam3d.camera import fundamental_from_cameras

    F = fundamental_from_cameras(ca, cb)
    out = []
    (w_a, h_a), (w_b, h_b) = (ca.intrinsics.width, ca.intrinsics.height), (cb.intrinsics.width, cb.intrinsics.height)
    (c_a, s_a), (c_b, s_b) = tv.centre_scale(w_a, h_a), tv.centre_scale(w_b, h_b)
    Ta = np.array([[s_a, 0, c_a[0]], [0, s_a, c_a[1]], [0, 0, 1.0]])
    Tb = np.array([[s_b, 0, c_b[0]], [0, s_b, c_b[1]], [0, 0, 1.0]])
    Fs = Tb.T @ F @ Ta
    f2a, f2b = tv.bougnoux_f2(Fs / np.linalg.norm(Fs))
    for f2, s, c in ((f2a, s_a, ca), (f2b, s_b, cb)):
        out.append(focal_err(np.sqrt(f2) * s, c.intrinsics.f) if f2 > 0 else float("nan"))
    return tv.principal_axes_distance(Fs / np.linalg.norm(Fs)), out[0], out[1]


def _lines_lam(rec: dict | None) -> float | None:
    """A single view's line-based lam when it rests on enough straight arcs (as stage._single_lam(require_ok=False))."""
    if not rec or not np.isfinite(rec.get("lam", np.nan)) or rec.get("n_arcs_straight", 0) < sv.SingleViewConf().min_arcs:
        return None
    return float(rec["lam"])


def _anchor(rec: dict | None) -> tuple[float, float] | None:
    if not rec or rec["status"] != "ok" or not np.isfinite(rec["f"]):
        return None
    return rec["f"], rec["f_std"] if np.isfinite(rec["f_std"]) else 0.05 * rec["f"]


def _background_paths(name: str, cam: str) -> list[Path]:
    return [RESULTS_DIR / name / "cams" / cam / "background.png", TWINS_DIR / name / f"background_{cam}.png",
            STATIC_TWINS_DIR / name / f"background_{cam}.png"]


def _background(name: str, cam: str) -> np.ndarray | None:
    for p in _background_paths(name, cam):
        if p.is_file():
            return io.read_image(p)
    return None


def _twin_summary(rows: list[dict]) -> None:
    print("\nTwins summary (cameras of all generated twins; a failed calibration counts as missing, see the tables)")
    mtf = meant_to_fail_two_view()
    med = lambda v: _fmt(np.nanmedian(v) if np.isfinite(v).any() else np.nan, 1)  # noqa: E731
    mean = lambda v: _fmt(np.nanmean(v) if np.isfinite(v).any() else np.nan, 3)  # noqa: E731
    mx = lambda v: _fmt(np.nanmax(v) if np.isfinite(v).any() else np.nan, 3)  # noqa: E731
    for kind, label in (("pure", "two-view pure (both focals from F)"), ("product", "two-view product (calib_two_view.json)")):
        sel = [r for r in rows if r["kind"] == kind]
        if not sel:
            continue
        well = [r for r in sel if r["set"] not in mtf]
        ferr_w = [e for r in well for e in r["f_err"]]
        ok = [e for r in sel if r["status"] == "ok" for e in r["f_err"]]
        n_ok = sum(r["status"] == "ok" for r in sel)
        print(f"  {label}: focal error median over the cameras of the twins not meant to fail "
              f"({', '.join(r['set'] for r in well) or 'none'}; meant to fail per benchmarks/twin_expectations.json: "
              f"{', '.join(sorted(mtf & {r['set'] for r in sel})) or 'none'}): {med(ferr_w)} % (target <= 5 %, any status); "
              f"over status-ok pairs {med(ok) if ok else '-'} % ({n_ok}/{len(sel)} pairs ok); over all cameras with a value "
              f"{med([e for r in sel for e in r['f_err']])} %")
        rk = [e for r in sel for e in r["ray_k"]]
        rc = [e for r in sel for e in r["ray_dist"]]
        print(f"  {label}: distortion ray_k (true f and principal point, only k estimated) mean {mean(rk)} deg over "
              f"{int(np.isfinite(rk).sum())} cameras, max {mx(rk)} (target <= 0.2); ray_c (centred principal point) mean {mean(rc)} deg")
    single = [r for r in rows if r["kind"] == "single"]
    ok = [r for r in single if r["status"] == "ok"]
    if single:
        print(f"  single-view: {len(ok)}/{len(single)} cameras ok; focal error where ok: median "
              f"{med([r['f_err'] for r in ok]) if ok else '-'} %, max {mx([r['f_err'] for r in ok]) if ok else '-'} % "
              f"(target <= 10 %); distortion ray_k where k found (any status): mean {mean([r['ray_dist'] for r in single])} deg")


# ---------------------------------------------------------------- twins: is focal-from-F well posed?
EXPECTATIONS = REPO / "benchmarks" / "twin_expectations.json"


def _visible_points(world, ca, cb, uv_a: np.ndarray) -> np.ndarray:
    """World points [M x 3]: the static-scene hits of ca's rays through uv_a [N x 2] that cb
    sees unoccluded and inside its image."""
    from webcam3d.synth.scene import world_rays

    D = world_rays(ca, uv_a)
    t, _ = world.scene.intersect(ca.pose.centre, D)
    X = (ca.pose.centre + t[:, None] * D)[np.isfinite(t)]
    ub, depth = cb.project(X)
    X = X[(depth > 0) & cb.in_image(ub)]
    Db = X - cb.pose.centre
    dist = np.linalg.norm(Db, axis=1)
    tb, _ = world.scene.intersect(cb.pose.centre, Db / np.maximum(dist[:, None], 1e-9))
    return X[np.abs(tb - dist) < 1e-3 * dist + 0.05]


def scene_points(name: str, uv_a: np.ndarray | None, n: int = 600, seed: int = 0) -> tuple[np.ndarray, str]:
    """World points [M x 3] of the twin's static scene seen by both cameras: the ray through
    each pixel uv_a of cam0 (our matches) hit with the scene, kept where cam1 sees the same
    point unoccluded; without matches (or when they lie off the static scene, e.g. on clouds)
    random pixels of both cameras. Returns (points, which of the two)."""
    from webcam3d.synth import generate as g

    world = g.build_world(g.resolve_spec(name), 0)
    (ca, _, _), (cb, _, _) = world.cams[:2]
    rng = np.random.default_rng(seed)
    X = _visible_points(world, ca, cb, uv_a) if uv_a is not None and len(uv_a) >= 50 else np.zeros((0, 3))
    src = f"own {TWIN_MATCHER} match locations"
    if len(X) < 50:
        src = "random pixels of both cameras"
        rand = lambda c: rng.uniform([0, 0], [c.intrinsics.width, c.intrinsics.height], (20 * n, 2))  # noqa: E731
        X = np.concatenate([_visible_points(world, ca, cb, rand(ca)), _visible_points(world, cb, ca, rand(cb))])
    if len(X) > n:
        X = X[rng.choice(len(X), n, replace=False)]
    return X, src


def posedness(names: list[str] | None = None, write: bool = False) -> dict:
    """Ground-truth conditioning of focal-from-F for each twin (webcam3d.calib.posedness) on
    points where our matches are (cached own matches; random scene points otherwise)."""
    from webcam3d.calib.posedness import focal_from_f_conditioning

    out = {}
    print("\nTwins: is 'both focals from F' well posed? (ground-truth cameras; noise test: 0.5 px on exact matches at our match locations)")
    print(f"{'twin':8} {'axes_d':>6} {'ctr_err%':>11} {'pp_off':>9} {'pp_tol':>6} {'noise_err%':>11} {'f2<0':>9} {'pts':>4} {'axis_ang':>8}  verdict")
    for name in names or TWIN_NAMES:
        d = _twin_dir(name)
        if d is None:
            print(f"{name:8} not generated")
            continue
        gt = io.read_gt_cameras(d / "ground_truth")
        a, b = sorted(gt)[:2]
        cache = MATCH_CACHE / f"{name}_{a}__{b}_{TWIN_MATCHER}.npz"
        uv = np.load(cache)["xa"] if cache.is_file() else None
        uv = uv if uv is not None and len(uv) >= 50 else None
        X, src = scene_points(name, uv)
        rec = focal_from_f_conditioning(gt[a][0], gt[b][0], X)
        rec["points_from"] = src
        out[name] = rec
        ce, ne, neg = rec["focal_err_centred_pp"], rec["noise_focal_err_median"], rec["noise_f2_negative"]
        print(f"{name:8} {rec['axes_distance_centred_pp']:6.4f} {_fmt(ce[0], 1):>5}/{_fmt(ce[1], 1):<5} {rec['pp_offset_px'][0]:4.1f}/{rec['pp_offset_px'][1]:<4.1f} "
              f"{rec['pp_tolerance_px']:6.1f} {_fmt(ne[0], 1):>5}/{_fmt(ne[1], 1):<5} {_fmt(neg[0], 2)}/{_fmt(neg[1], 2)} {rec['n_points']:4d} {rec['optical_axes_angle_deg']:8.1f}  "
              f"{'MEANT TO FAIL: ' + rec['reason'] if rec['meant_to_fail'] else 'well posed'}; {rec['pp_note']}")
    if write:
        keep = ("meant_to_fail", "reason", "pp_robust", "pp_note", "axes_distance_centred_pp", "focal_err_centred_pp", "pp_offset_px", "pp_tolerance_px",
                "plausible_pp_error_px", "noise_focal_err_median", "noise_f2_negative", "n_points", "points_from")
        old = io.read_json(EXPECTATIONS)["two_view_focal"] if EXPECTATIONS.is_file() else {}  # --only updates those twins
        io.write_json({"criterion": "webcam3d.calib.posedness.focal_from_f_conditioning (target 5 %, 0.5 px noise, "
                       "plausible principal-point error 1 % of the larger width); written by "
                       "benchmarks/calibration.py --posedness --write-expectations",
                       "two_view_focal": old | {n: {k: r[k] for k in keep} for n, r in out.items()}}, EXPECTATIONS)
        print(f"wrote {EXPECTATIONS}")
    return out


def meant_to_fail_two_view() -> set[str]:
    """Twins recorded in benchmarks/twin_expectations.json as meant to fail the two-view focal."""
    if not EXPECTATIONS.is_file():
        return set()
    return {n for n, r in io.read_json(EXPECTATIONS)["two_view_focal"].items() if r["meant_to_fail"]}


# ---------------------------------------------------------------- speed
def speed() -> None:
    from webcam3d.camera import Camera, Pose

    rng = np.random.default_rng(0)
    a = Camera("a", Intrinsics.centred(1920, 1080, 1400.0, -0.3), Pose.look_at([0, -20, 5], [0, 0, 0]))
    b = Camera("b", Intrinsics.centred(1280, 720, 900.0, -0.15), Pose.look_at([15, -12, 8], [1, 0, 1]))
    X = rng.uniform([-8, -8, -2], [8, 8, 6], (8000, 3))
    ua, ub = a.project(X)[0], b.project(X)[0]
    m = a.in_image(ua) & b.in_image(ub)
    ua, ub = ua[m][:2000] + rng.normal(0, 0.5, (2000, 2)), ub[m][:2000] + rng.normal(0, 0.5, (2000, 2))
    out = rng.random(2000) < 0.3
    ub[out] = rng.uniform([0, 0], [1280, 720], (out.sum(), 2))
    times, cpu = [], []
    for seed in range(3):
        c0 = time.process_time()
        rec = tv.calibrate_two_view(ua, ub, (1920, 1080), (1280, 720), tv.TwoViewConf(seed=seed))
        times.append(rec["seconds"])
        cpu.append(time.process_time() - c0)
    print(f"\nSpeed: two-view calibration, 2000 matches (30 % outliers, 0.5 px noise): median {np.median(times):.2f} s wall, "
          f"{np.median(cpu):.2f} s CPU (runs {', '.join(f'{t:.2f}' for t in times)} s wall; target <= 5 s on 2 shared cores; "
          f"load average {os.getloadavg()[0]:.1f}; status {rec['status']}, "
          f"f_a err {focal_err(rec['f_a'], 1400):.1f} %, f_b err {focal_err(rec['f_b'], 900):.1f} %)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--twins", action="store_true")
    ap.add_argument("--wildtrack", action="store_true")
    ap.add_argument("--speed", action="store_true")
    ap.add_argument("--single-only", action="store_true", help="WILDTRACK: skip the two-view part")
    ap.add_argument("--make-twins", default="", help="comma list (or 'all'): render twin backgrounds + cameras first")
    ap.add_argument("--matcher", choices=["sift", "learned"], default="sift", help="WILDTRACK two-view matches")
    ap.add_argument("--pairs", default="", help="WILDTRACK: only these pairs, e.g. C1-C4,C1-C7")
    ap.add_argument("--twins-dir", default="", help="generated twins (default results/twins), e.g. /work/main/results/twins (read only)")
    ap.add_argument("--results-dir", default="", help="the workflow's results (verified matches, backgrounds), e.g. /work/main/results (read only)")
    ap.add_argument("--posedness", action="store_true", help="twins: ground-truth conditioning of focal-from-F")
    ap.add_argument("--write-expectations", action="store_true", help="with --posedness: record the verdicts in benchmarks/twin_expectations.json")
    ap.add_argument("--only", default="", help="twins: only these (comma list)")
    ap.add_argument("--twin-matcher", choices=["sift", "learned"], default="sift",
                    help="twins: matches when the workflow has none (own SIFT or ALIKED+LightGlue)")
    args = ap.parse_args()
    global TWIN_MATCHER, TWINS_DIR, RESULTS_DIR
    TWIN_MATCHER = args.twin_matcher
    if args.twins_dir:
        TWINS_DIR = Path(args.twins_dir)
    if args.results_dir:
        RESULTS_DIR = Path(args.results_dir)
    if args.make_twins:
        make_static_twins(TWIN_NAMES if args.make_twins == "all" else args.make_twins.split(","))
    every = not (args.twins or args.wildtrack or args.speed or args.posedness)
    if args.posedness:
        posedness(args.only.split(",") if args.only else None, args.write_expectations)
    if every or args.speed:
        speed()
    if every or args.twins:
        twins(args.only.split(",") if args.only else None)
    if every or args.wildtrack:
        wildtrack(two_view=not args.single_only, matcher=args.matcher, only_pairs=set(args.pairs.split(",")) if args.pairs else None)


if __name__ == "__main__":
    main()
