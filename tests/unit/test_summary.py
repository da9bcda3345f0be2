from webcam3d import io, summary


def test_all_datasets_tables(tmp_path):
    infos = {c: {"width": 640, "height": 480, "fps": f, "frames": 100, "duration": 100 / f} for c, f in (("cam0", 10.0), ("cam1", 15.0))}
    entry = {"twin": "x", "pairs": ["cam0__cam1"], "reference": "cam0"}
    rec = summary.dataset_record("x", entry, infos, {"object_kinds": ["ships"], "n_objects": 30, "n_objects_in_both": 22})
    io.write_json(rec, tmp_path / "x.json")
    out = summary.write_all_datasets([tmp_path / "x.json"], tmp_path / "all")
    md = (out / "datasets.md").read_text()
    assert "| x | 2 | 640x480, 640x480 | 10, 15 | ships | 30 | 22 | 10.0 |" in md
