"""Report sections: the sync table names candidates accepted by cycle consistency."""

from __future__ import annotations

from report_fixture import make_dataset_dir

from webcam3d.report.collect import collect


def test_sync_section_names_candidates_accepted_by_cycles(tmp_path):
    """A pair whose candidate the joint solve accepted shows the candidate's numbers and says so."""
    from webcam3d.io import read_json, write_json
    from webcam3d.report.sections import sync_section

    d, gt = make_dataset_dir(tmp_path, "cyc", stages=("sync",))
    sj = next((d / "pairs").glob("*/sync.json"))
    rec = read_json(sj)
    write_json({"status": "failed", "reason": "ambiguous offset", "candidate": rec | {"status": "unreliable",
                                                                                   "beta_b": 1.2875}}, sj)
    pair = sj.parent.name
    html_ = sync_section(collect(d, gt))
    assert "accepted by cycle consistency" not in html_ and "1.288" not in html_
    write_json({"pairs_accepted_by_cycles": [pair], "cycle_tol_frames": 2.0,
                "candidates": {pair: {"accepted": True, "reason": "closes the triangles via cam9"}}}, d / "sync.json")
    html_ = sync_section(collect(d, gt))
    assert f"accepted by cycle consistency: {pair}" in html_ and "closes the triangles via cam9" in html_ and "1.288" in html_


def test_tracks_only_camera_shows_no_images(tmp_path):
    """A camera whose camera.json says it has no images: the calibration table says so for its
    single view, the matching table (without a summary) for its pairs."""
    from webcam3d.io import read_json, write_json
    from webcam3d.report.sections import calibration_section, matching_section

    d, gt = make_dataset_dir(tmp_path, "tonly", stages=("sync",))
    cam = sorted(p.name for p in (d / "cams").iterdir())[-1]
    write_json(read_json(d / "cams" / cam / "camera.json") | {"images": False}, d / "cams" / cam / "camera.json")
    c = collect(d, gt)
    assert "no images (tracks only)" in calibration_section(c) and "no images (tracks only)" in matching_section(c)
