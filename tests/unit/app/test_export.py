from __future__ import annotations

import sys
from pathlib import Path

import cv2  # noqa: F401
import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from recon_fixture import make_recon_dir, scene  # noqa: E402

from webcam3d.app.cli import main as cli_main  # noqa: E402
from webcam3d.app.export import export, frustum_mesh, image_corner_rays, palette  # noqa: E402
from webcam3d.io import InputError, read_json, read_ply_vertices, write_ply  # noqa: E402


@pytest.fixture(scope="module")
def recon(tmp_path_factory):
    return make_recon_dir(tmp_path_factory.mktemp("recon") / "reconstruction")


def test_export_writes_every_format(recon, tmp_path):
    out = tmp_path / "export"
    files = export(recon, out)
    names = {p.name for p in files}
    assert {"points.ply", "points.csv", "cameras.ply", "cameras.csv", "trajectories.csv",
            "trajectories.parquet", "trajectories.ply", "colmap", "README.txt", "export.json"} <= names
    cams, X, colours, traj = scene()
    pts = pd.read_csv(out / "points.csv").sort_values("point3D_id")
    np.testing.assert_allclose(pts[["x", "y", "z"]].to_numpy(), X, atol=1e-9)
    np.testing.assert_array_equal(pts[["red", "green", "blue"]].to_numpy(), colours)
    ply = read_ply_vertices(out / "points.ply")
    np.testing.assert_allclose(ply[["x", "y", "z"]].to_numpy(), X, atol=1e-5)  # float32
    np.testing.assert_array_equal(ply[["red", "green", "blue"]].to_numpy(), colours)
    # camera centres in the CSV are the true centres; frustum apex is the centre
    cc = pd.read_csv(out / "cameras.csv")
    np.testing.assert_allclose(cc[["centre_x", "centre_y", "centre_z"]].to_numpy(), [c.pose.centre for c in cams], atol=1e-9)
    fr = read_ply_vertices(out / "cameras.ply")
    assert len(fr) == 10
    np.testing.assert_allclose(fr[["x", "y", "z"]].to_numpy()[[0, 5]], [c.pose.centre for c in cams], atol=1e-4)
    tr = pd.read_parquet(out / "trajectories.parquet")
    pd.testing.assert_frame_equal(tr, pd.read_csv(out / "trajectories.csv"), check_dtype=False)
    assert len(read_ply_vertices(out / "trajectories.ply")) == len(traj)
    meta = read_json(out / "export.json")
    assert meta["status"] == "ok" and meta["skipped"] == {}
    import pycolmap

    assert pycolmap.Reconstruction(str(out / "colmap")).num_points3D() == len(X)


def test_frustum_corners_project_to_image_corners():
    cams, *_ = scene()
    for cam in cams:
        i = cam.intrinsics
        rays = image_corner_rays("SIMPLE_DIVISION", i.params, i.width, i.height)
        verts, faces, edges = frustum_mesh([cam.pose], [rays], 2.0)
        assert verts.shape == (5, 3) and faces.shape == (4, 3) and edges.shape == (8, 2)
        uv, depth = cam.project(verts[1:])
        np.testing.assert_allclose(uv, [[0, 0], [i.width, 0], [i.width, i.height], [0, i.height]], atol=1e-6)
        np.testing.assert_allclose(depth, 2.0)


def test_corner_rays_other_model_via_pycolmap():
    rays = image_corner_rays("PINHOLE", [500.0, 500.0, 320.0, 240.0], 640, 480)
    np.testing.assert_allclose(rays[0], [-0.64, -0.48, 1.0])


def test_partial_reconstruction_exports_what_exists(tmp_path):
    recon = make_recon_dir(tmp_path / "r")
    (recon / "trajectories.parquet").unlink()
    meta = read_json(export(recon, tmp_path / "e")[-1])
    assert meta["skipped"] == {"trajectories": "no trajectories.parquet"}
    assert not (tmp_path / "e" / "trajectories.csv").exists()


def test_export_errors(tmp_path, recon):
    with pytest.raises(InputError, match="does not exist"):
        export(tmp_path / "missing", tmp_path / "o")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no sparse/"):
        export(tmp_path / "empty", tmp_path / "o")
    with pytest.raises(InputError, match="must differ"):
        export(recon, recon)
    with pytest.raises(ValueError, match="first vertex properties"):
        write_ply(tmp_path / "x.ply", {"y": np.zeros(2), "x": np.zeros(2), "z": np.zeros(2)})


def test_palette_distinct():
    c = palette(np.arange(8))
    assert c.shape == (8, 3) and len({tuple(r) for r in c}) == 8


def test_cli_export(recon, tmp_path, capsys):
    assert cli_main(["export", str(recon), str(tmp_path / "cli")]) == 0
    assert "points.ply" in capsys.readouterr().out
    assert cli_main(["export", str(tmp_path / "nope"), str(tmp_path / "cli2")]) == 2
    assert "does not exist" in capsys.readouterr().err


def _cut(path: Path, keep: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize(
    "damage,msg",
    [
        (lambda s: (s / "points3D.txt").unlink(), r"incomplete COLMAP model \(no points3D.txt\)"),
        (lambda s: [(s / f).unlink() for f in ("cameras.txt", "images.txt")], "no cameras.txt, images.txt"),
        (lambda s: _cut(s / "points3D.txt", 0.5), "points3D.txt: COLMAP model file is cut short"),
        (lambda s: _cut(s / "images.txt", 0.7), "images.txt: COLMAP model file is cut short"),
        (lambda s: _cut(s / "cameras.txt", 0.9), "cameras.txt: COLMAP model file is cut short"),
        # cut at a line boundary: fewer lines than the header promises
        (lambda s: (s / "points3D.txt").write_text("".join((s / "points3D.txt").read_text().splitlines(True)[:-3])),
         r"points3D.txt: COLMAP model file is cut short \(57 data lines, its header promises 60\)"),
    ],
)
def test_export_of_a_half_written_sparse_fails_with_one_line(tmp_path, capsys, damage, msg):
    recon = make_recon_dir(tmp_path / "r")
    damage(recon / "sparse")
    with pytest.raises(InputError, match=msg):
        export(recon, tmp_path / "e")
    assert not (tmp_path / "e").exists(), "nothing written before the check"
    assert cli_main(["export", str(recon), str(tmp_path / "e2")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("webcam3d: error:") and "sparse" in err


def test_export_of_an_empty_model(tmp_path):
    from webcam3d.io import write_colmap_text

    recon = make_recon_dir(tmp_path / "r")
    import shutil

    shutil.rmtree(recon / "sparse")
    write_colmap_text(recon / "sparse", [])  # what a failed reconstruction writes
    export(recon, tmp_path / "e")
    assert len(pd.read_csv(tmp_path / "e" / "points.csv")) == 0
