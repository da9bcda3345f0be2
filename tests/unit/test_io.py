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
    with pytest.raises(io.InputError, match="no numeric rows"):
        io.read_supplied_tracks(p)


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
