import numpy as np
import pandas as pd
import pytest

from webcam3d import io, schemas
from webcam3d.camera import Camera, Intrinsics, Pose


def test_table_roundtrip_and_schema_errors(tmp_path):
    df = pd.DataFrame({"frame": np.arange(3), "t": np.arange(3) / 10})
    p = io.write_table(df, tmp_path / "f.parquet", schemas.FRAMES)
    pd.testing.assert_frame_equal(io.read_table(p, schemas.FRAMES), df)
    with pytest.raises(ValueError, match="missing columns"):
        io.write_table(df.drop(columns="t"), tmp_path / "g.parquet", schemas.FRAMES)
    with pytest.raises(ValueError, match="dtype"):
        io.write_table(pd.DataFrame({"frame": ["a"], "t": [0.0]}), tmp_path / "h.parquet", schemas.FRAMES)
    with pytest.raises(io.InputError, match="nope.parquet"):
        io.read_table(tmp_path / "nope.parquet", schemas.FRAMES)


def test_json_handles_numpy_and_nan(tmp_path):
    p = io.write_json({"a": np.float64(1.5), "b": np.arange(2), "c": float("nan"), "d": np.bool_(True)}, tmp_path / "r.json")
    assert io.read_json(p) == {"a": 1.5, "b": [0, 1], "c": None, "d": True}


def test_camera_record_roundtrip(tmp_path):
    cam = Camera("cam0", Intrinsics(640, 480, 500.0, 320.0, 240.0, -0.3), Pose.look_at([5, -10, 3], [0, 0, 0]))
    rec = io.camera_record(cam, 15.0, 2.5)
    io.write_json({"cam0": rec}, tmp_path / "cameras.json")
    back, fps, t0 = io.read_gt_cameras(tmp_path)["cam0"]
    assert fps == 15.0 and t0 == 2.5 and back.intrinsics == cam.intrinsics
    np.testing.assert_allclose(back.pose.R, cam.pose.R, atol=1e-12)


def test_supplied_tracks_drone_format(tmp_path):
    p = tmp_path / "cam0.txt"
    p.write_text("frame no. x y\n1 0 0\n2 10.5 20.5\n3 11 21\n3 0 0\n")
    df = io.read_supplied_tracks(p)
    assert list(df.frame) == [2, 3] and list(df.x) == [10.5, 11.0]
    schemas.TRACKS.validate(df)
    p.write_text("a b\n")
    with pytest.raises(io.InputError, match="no data rows"):
        io.read_supplied_tracks(p)


def test_supplied_tracks_header_names_the_columns(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("track_id,frame,x,y\n7,2,10.5,20.5\n7,3,11,21\n8,3,50,60\n")
    df = io.read_supplied_tracks(p, 160, 120)
    assert list(df.track_id) == [7, 7, 8] and list(df.frame) == [2, 3, 3] and list(df.x) == [10.5, 11.0, 50.0]
    p.write_text("frame x y track_id\n1 10 20 0\n1 30 40 1\n")  # positional order, two objects
    assert list(io.read_supplied_tracks(p).track_id) == [0, 1]


def test_supplied_tracks_parquet(tmp_path):
    p = tmp_path / "t.parquet"
    pd.DataFrame({"frame": [0, 1], "x": [1.0, 2.0], "y": [3.0, 4.0], "w": [5.0, 5.0]}).to_parquet(p)
    df = io.read_supplied_tracks(p)
    assert list(df.w) == [5.0, 5.0] and list(df.score) == [1.0, 1.0] and list(df.track_id) == [0, 0]


def test_supplied_tracks_one_line_per_problem(tmp_path):
    p = tmp_path / "t.txt"
    p.write_text("frame x y\n" + "".join(f"{i} inf 5\n" for i in range(8)))
    with pytest.raises(io.InputError) as err:
        io.read_supplied_tracks(p)
    lines = str(err.value).splitlines()
    assert [ln.split(": ", 1)[0] for ln in lines[:5]] == [f"{p} line {n}" for n in range(2, 7)]
    assert lines[5] == f"{p}: 3 more problems like these" and len(lines) == 6


def test_control_point_ids_may_be_text(tmp_path):
    p = tmp_path / "cp.csv"
    p.write_text("point_id,camera,x,y\ncp00,cam0,1.5,2\ntower,cam0,3,4\ntower,cam1,5,6\n")
    df = io.read_control_points(p, {"cam0": (160, 120), "cam1": (160, 120)})
    assert list(df.point_id) == ["cp00", "tower", "tower"] and list(df.camera) == ["cam0", "cam0", "cam1"]
    schemas.CONTROL_POINTS.validate(df)
    p.write_text("point_id,camera,x,y\n3,cam0,1.5,2\n00,cam1,3,4\n")  # 00 is not the integer 0
    assert list(io.read_control_points(p).point_id) == ["3", "00"]
    p.write_text("point_id,camera,x,y\n3,cam0,1.5,2\n0,cam1,3,4\n")
    df = io.read_control_points(p)
    assert df.point_id.dtype == np.int64 and list(df.point_id) == [3, 0]


def test_control_points_read_as_pandas_reads_them(tmp_path):
    """Integer ids: the same table as pandas' reader gives (the twins' e_cp depend on it)."""
    p = tmp_path / "cp.csv"
    rng = np.random.default_rng(0)
    pd.DataFrame({"point_id": np.repeat(np.arange(20), 2), "camera": ["cam0", "cam1"] * 20,
                  "x": rng.uniform(0, 640, 40), "y": rng.uniform(0, 480, 40)}).to_csv(p, index=False, float_format="%.4f")
    pd.testing.assert_frame_equal(io.read_control_points(p), pd.read_csv(p))


def test_drone_files_load_as_they_are():
    from tests.conftest import real_data

    d = real_data("drone", "dataset3", "detections")
    for f in sorted(d.glob("cam*.txt")):
        df = io.read_supplied_tracks(f)
        assert len(df) > 100 and not ((df.x == 0) & (df.y == 0)).any()
        assert df.frame.is_unique


def test_video_info_errors(tmp_path):
    with pytest.raises(io.InputError, match="does not exist"):
        io.video_info(tmp_path / "none.mp4")
