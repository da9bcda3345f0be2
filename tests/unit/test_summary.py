from webcam3d import io, summary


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
