import numpy as np
import pytest

from tests.conftest import write_moving_square_video
from webcam3d import frames
from webcam3d.io import InputError


def test_sample_indices():
    np.testing.assert_array_equal(frames.sample_indices(10, 3), [0, 4, 9])
    assert len(frames.sample_indices(5, 60)) == 5
    assert len(frames.sample_indices(0, 60)) == 0


def test_background_removes_moving_object(tmp_path):
    import cv2

    v = write_moving_square_video(tmp_path / "v.mp4", n_frames=60)
    table, bg, info = frames.sample_video(str(v), frames.FramesConf(n_samples=30), progress=False)
    assert info["fps"] == 10 and info["frames"] == 60 and len(table) == 30
    np.testing.assert_allclose(table.t, table.frame / 10.0)
    # the red square moves through every column: the median must not be red anywhere
    red = (bg[..., 2] > 200) & (bg[..., 1] < 60) & (bg[..., 0] < 60)
    first = cv2.VideoCapture(str(v)).read()[1]
    red_first = (first[..., 2] > 200) & (first[..., 1] < 60) & (first[..., 0] < 60)
    assert red_first.sum() > 50 and red.sum() < 0.05 * red_first.sum()


def test_too_few_frames_and_bad_video(tmp_path):
    v = write_moving_square_video(tmp_path / "v.mp4", n_frames=5)
    with pytest.raises(InputError, match="only 5 frames"):
        frames.sample_video(str(v), frames.FramesConf(min_frames=10), progress=False)
    bad = tmp_path / "bad.mp4"
    bad.write_text("nope")
    with pytest.raises(InputError, match="bad.mp4"):
        frames.sample_video(str(bad), frames.FramesConf(), progress=False)


def test_fps_override(tmp_path):
    v = write_moving_square_video(tmp_path / "v.mp4", n_frames=20)
    table, _, info = frames.sample_video(str(v), frames.FramesConf(n_samples=5), fps=25.0, progress=False)
    assert info["fps"] == 25.0 and info["container_fps"] == 10.0
    np.testing.assert_allclose(table.t, table.frame / 25.0)
