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


def test_background_equals_object_free_render_of_a_twin(tmp_path):
    """The workflow's background (temporal median of sampled frames) equals the exact
    object-free, noise-free render of a synthetic twin within noise and compression."""
    from tests.unit.synth.common import tiny_spec
    from webcam3d import io
    from webcam3d.synth import generate_twin

    import cv2

    # 8 s: every object passes; a pixel covered more than half of the time cannot be recovered
    manifest = generate_twin(tiny_spec(duration=8.0), tmp_path, seed=5, progress=False)
    for cam in manifest["cameras"]:
        _, bg, _ = frames.sample_video(str(tmp_path / f"{cam}.mp4"), frames.FramesConf(n_samples=30), progress=False)
        exact = io.read_image(tmp_path / f"background_{cam}.png").astype(float)
        diff = np.abs(bg.astype(float) - exact)
        assert diff.mean() < 3.5, (cam, diff.mean())  # noise + mp4v (measured 2.5-2.7 DN)
        assert np.percentile(diff.max(axis=2), 99) < 25, cam  # measured 14-15 DN
        blurred = np.abs(cv2.GaussianBlur(bg.astype(float), (5, 5), 1.5) - cv2.GaussianBlur(exact, (5, 5), 1.5))
        assert blurred.max() < 25, cam  # no object-sized residue left behind (measured p99 4.6)


def test_median_image_in_strips_equals_the_whole_stack_median():
    rng = np.random.default_rng(0)
    stack = rng.integers(0, 256, (7, 50, 31, 3), dtype=np.uint8)
    whole = np.median(stack, axis=0).round().astype(np.uint8)
    for rows in (1, 16, 64):
        np.testing.assert_array_equal(frames.median_image(stack, rows=rows), whole)


def test_peak_memory_grows_with_the_frames_held():
    conf = frames.FramesConf(n_samples=60)
    small, large = frames.peak_memory_mb(1280, 720, conf), frames.peak_memory_mb(3840, 2160, conf)
    held = 60 * 3840 * 2160 * 3 / 2**20  # the sampled 4K frames held at once, MB
    assert large > held > small and large - small > 8 * 60 * 1280 * 720 * 3 / 2**20
