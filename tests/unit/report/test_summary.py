import pandas as pd

from webcam3d import io
from webcam3d.io import write_json
from webcam3d.report import summary


def test_all_datasets_tables(tmp_path):
    infos = {c: {"width": 640, "height": 480, "fps": f, "frames": 100, "duration": 100 / f} for c, f in (("cam0", 10.0), ("cam1", 15.0))}
    entry = {"twin": "x", "pairs": ["cam0__cam1"], "reference": "cam0"}
    rec = summary.dataset_record("x", entry, infos, {"kinds": ["ships"], "objects": 30, "objects_seen_by_all": 22})
    io.write_json(rec, tmp_path / "x.json")
    out = summary.write_all_datasets([tmp_path / "x.json"], tmp_path / "all")
    md = (out / "datasets.md").read_text()
    assert "| x | 2 | 640x480, 640x480 | 10, 15 | ships | 30 | 22 | 10.0 |" in md


def test_matching_table(tmp_path):
    import pandas as pd

    d = tmp_path / "x"
    d.mkdir()
    rows = [
        {"pair": "a__b", "matcher": m, "estimator": e, "tentative": 100, "verified": v, "status": "ok", "confidence": 0.9, "reason": ""}
        for (m, e, v) in (("sift", "ransac", 10), ("sift", "magsac", 12), ("learned", "ransac", 50), ("learned", "magsac", 60))
    ]
    pd.DataFrame(rows).to_parquet(d / "matching.parquet")
    md = summary.write_matching_table([d / "matching.parquet"], tmp_path / "all").read_text()
    assert "| x | a__b | 100 | 10 (ok) | 12 (ok) | 100 | 50 (ok) | 60 (ok) |" in md


def _metrics(status="ok", e_traj=0.5, rot=0.1, focal=1.0, traj3d=0.5, e_cp=0.4):
    return {"status": status, "reason": "" if status == "ok" else "nothing to initialise", "registered": ["cam0", "cam1"],
            "n_cameras": 2, "e_cp": {"all": {"mean": e_cp}}, "e_traj": {"all": {"median": e_traj}},
            "reconstruction": {"static_points": 100, "splines": 3}, "seconds": 5.0,
            "ground_truth": {"rotation_error_deg": rot, "translation_direction_error_deg": 0.5, "focal_error_pct": focal,
                             "trajectory_3d_error_pct": traj3d,
                             "cameras": {"cam1": {"sync_error_frames": 0.1}, "cam0": {"sync_error_frames": 0.0}}}}


def test_reconstruction_table_verdicts(tmp_path):
    from webcam3d.report.summary import write_reconstruction_table

    good, bad = tmp_path / "good", tmp_path / "bad"
    for d, variants, best in [(good, {"two-magsac-SO": _metrics(e_traj=2.0), "two-magsac-SD_sc": _metrics()}, "two-magsac-SD_sc"),
                              (bad, {"two-magsac-SO": _metrics(e_traj=0.3), "two-magsac-SD_sc": _metrics(focal=7.0)}, "two-magsac-SD_sc")]:
        for v, m in variants.items():
            write_json(m, d / "variants" / v / "metrics.json")
        write_json({**variants[best], "recommended": best}, d / "reconstruction" / "metrics.json")
    write_json(_metrics(status="failed"), tmp_path / "none" / "reconstruction" / "metrics.json")
    md = write_reconstruction_table([good, bad, tmp_path / "none"], tmp_path / "out")
    rec = pd.read_csv(tmp_path / "out" / "reconstruction_recommended.csv", keep_default_na=False).set_index("dataset")
    assert rec.loc["good", "verdict"] == "met"
    assert "focal error (%) 7 > 3" in rec.loc["bad", "verdict"] and "SD_sc e_traj > SO's" in rec.loc["bad", "verdict"]
    assert rec.loc["none", "verdict"].startswith("failed: nothing to initialise")
    assert len(pd.read_csv(tmp_path / "out" / "reconstruction.csv")) == 4
    assert "met on 1 of 3 datasets judged" in md.read_text()


def test_sync_table_errors_against_ground_truth(tmp_path):
    from webcam3d.report.summary import write_sync_table

    d = tmp_path / "ds"
    write_json({"reference": "cam0", "cameras": {
        "cam0": {"alpha": 1 / 15, "beta": 0.0, "fps": 15.0, "status": "ok"},
        "cam1": {"alpha": 1 / 30 * 1.001, "beta": -4.0, "fps": 30.0, "status": "ok"}}}, d / "sync.json")
    gt = tmp_path / "gt"
    write_json({"cam0": {"fps": 15.0, "t0": 10.0}, "cam1": {"fps": 30.0, "t0": 6.01}}, gt / "cameras.json")
    write_sync_table([d], tmp_path / "out", gt_dirs={"ds": str(gt)})
    row = pd.read_csv(tmp_path / "out" / "sync.csv").iloc[0]
    assert row["camera"] == "cam1"
    assert abs(row["beta error (frames)"] - 0.01 * 30) < 1e-6  # frames of the faster camera
    assert abs(row["alpha error (%)"] - 0.1) < 1e-6
