"""Per-camera tracking of moving objects into 2D trajectories.

Default tracker (presets "mog2", "knn", "gauss"), per frame:
1. decode (the luma plane straight from FFmpeg when it is one, else BGR -> grey; decode.py);
2. background subtraction (OpenCV MOG2 or KNN, or GaussBackground, learning at the constant
   rate 1 / history; background.py) on the frame downscaled by `scale`, after a warm-up on
   median-cleaned copies of the first frames, which are decoded once and then tracked;
3. morphology (vertical-only closing joins a person's stacked parts but not neighbours;
   opening only where the warm-up shows speckle noise) and connected components -> blobs
   (statistics from the foreground pixels only; detection.py);
4. each blob's centre and box refined at full resolution against a slowly updated
   full-resolution background (one vectorised pass over the full-res foreground pixels of
   the row bands that hold blobs);
5. association (association.py): constant-velocity Kalman filters, Hungarian assignment on
   distance plus a grey-level appearance term, gated by the innovation; births confirmed
   after `min_hits`; deaths after `max_gap` missed frames; a blob holding two tracks'
   predictions (a merge) updates neither.
With detect_every = k > 1 only every k-th frame is processed (the others are grabbed, not
retrieved); the tracker steps in units of k frames. With segment_every = m > 1 steps 2-3
run on every m-th processed frame only; the processed frames between re-measure the last
segmentation's blobs at full resolution (step 4 in the blobs' grown label regions; a blob
without foreground there is dropped), so every processed frame is still measured (score 1);
meant for objects slower than one low-res pixel per segmentation interval.
One OpenCV thread and one FFmpeg decoding thread; with threads = 2 (3) decoding and the
low-res segmentation (steps 1-3 up to the connected components) run ahead in one (two)
worker threads: OpenCV releases the GIL, the tracks are identical.
After the last frame (postprocess.py): track pieces are joined across gaps (constant-velocity
extrapolation from full-size anchors), optionally the part tracks of one rigid object
(group_px > 0) joined into the union of their boxes, duplicate tracks dropped, stationary
and too-short tracks dropped, gaps bridged by linear interpolation (score 0).

Second tracker (preset "csrt", csrt.py): OpenCV's CSRT correlation tracker, one per object,
initialised from the same background-subtraction detections; meant for large slow objects
that a blob detector splits or loses when they stop contrasting with the background.

Output (video.py: track_video, the rule entry main): a TRACKS table (webcam3d.schemas.TRACKS):
track_id, frame (0-based video frame index), x, y (object centre, distorted pixels, COLMAP
convention: the centre of the top-left pixel is (0.5, 0.5)), w, h (box size, pixels), score
(1 = measured, 0 = bridged gap). Throughput (info["fps"]) counts everything but the
decode-only probe, which runs in chunks interleaved with the tracking so that
info["fps_ratio"] compares like with like.
"""

from webcam3d.tracking.association import MultiTracker
from webcam3d.tracking.background import GaussBackground, median_frames, subtractor
from webcam3d.tracking.conf import CONFS, TrackerConf, make_conf
from webcam3d.tracking.csrt import CsrtTracks
from webcam3d.tracking.decode import DecodeProbe, Paused, Stage, luma_mapping, read_frames
from webcam3d.tracking.detection import Detector, reported
from webcam3d.tracking.postprocess import (
    bridge_gaps,
    drop_duplicates,
    filter_tracks,
    group_tracks,
    link_tracklets,
    post_process,
)
from webcam3d.tracking.tables import array_to_table, empty_tracks, rows_to_table
from webcam3d.tracking.video import main, track_video

__all__ = [
    "CONFS",
    "CsrtTracks",
    "DecodeProbe",
    "Detector",
    "GaussBackground",
    "MultiTracker",
    "Paused",
    "Stage",
    "TrackerConf",
    "array_to_table",
    "bridge_gaps",
    "drop_duplicates",
    "empty_tracks",
    "filter_tracks",
    "group_tracks",
    "link_tracklets",
    "luma_mapping",
    "main",
    "make_conf",
    "median_frames",
    "post_process",
    "read_frames",
    "reported",
    "rows_to_table",
    "subtractor",
    "track_video",
]
