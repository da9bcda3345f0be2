# The nine default datasets: synthetic twins of the paper's Table 1 (Wu, Schindler, Albl),
# generated with exact ground truth by `webcam3d.synth` (rules/synth.smk).
datasets:
  croatia: {twin: croatia}
  # newyork: ships and planes. The ships' settings below (cam0 precision 0.61 -> 0.79, 7.8 -> 4.3 px);
  # its small ships break into bow and stern blobs, whose part tracks are joined (group_px: cam0
  # precision 0.80 -> 0.86, 2.1 -> 1.5 px, cam1 recall 0.29 -> 0.33; not on the other ship twins:
  # aalshav precision 0.95-0.98 -> 0.85-0.88, branpor cam0 recall 0.80 -> 0.68); the part tracks
  # that still swap bow and stern are dropped as duplicates of a longer track within 15 px, and
  # pieces are joined across 60 frames: cam0 precision 0.86 -> 0.92, switches 2.0 -> 0.95
  # (dup_px 12-20 alike; on the other ship twins dup_px 12 changes nothing; session 10)
  newyork:
    twin: newyork
    tracking: {background: video, history: 5000, centre: box, group_px: 15, group_tol_px: 10, dup_px: 15, link_gap: 60}
    cameras:                 # distant planes of a few pixels in the wide cam1: finer detection
      # slow (< 1 px/frame), 4x the pixels: segment every 3rd processed frame; gauss (as texair cam0):
      # fps ratio 0.47 -> 0.71, recall, precision, error and switches the same (session 10)
      cam1: {tracking: {scale: 0.5, open_px: 0, min_area: 4, segment_every: 3, method: gauss}}
  timesq:                    # detections on every frame: with detect_every 2 (interpolated crowd positions)
    twin: timesq             # the recommended SO's 3D trajectory error was 3.3 %, with 1 it is 0.30 %
    # merged blobs split among the tracks they hold (session 11): ID switches 2.52 / 3.07 ->
    # 2.38 / 2.83, recall 0.92 / 0.86 -> 0.93 / 0.89; the recommended SO's sync error 0.15 -> 0.10
    # frame, 3D trajectory error 0.51 -> 0.42 %; costs ~25 % of the throughput (0.36 -> 0.28).
    # Not on croatia: its ok variants' rotation error 0.34-0.44 -> 0.49-0.58 deg (> 0.5)
    tracking: {detect_every: 1, split_area_ratio: 2.0}
  # Ships: the initial background from the whole video (a slow ship present at the start is
  # not part of it) and a background model with a long memory (MOG2 history 5000 frames: a
  # hull crossing at < 1.5 px/frame does not fade into it and break up): precision 0.46-0.77
  # -> 0.91-0.99, median error 1.8-17 -> 1.8-4.6 px, ID switches per track 0.8-13 -> 0.4-2.1;
  # recall falls where ships cross one another (one blob; docs/benchmarks/tracking_twins.txt).
  # Ships report the middle of their visible extent (centre: box; the filter still follows the
  # centroid, which sits where the hull contrasts most): median error 1.8-4.6 -> 0.5-2.1 px,
  # switches and recall about the same (docs/benchmarks/tracking_twins.txt, session 9)
  aalshav:                   # slow ships (< 1.5 px/frame): segment every 2nd processed frame (throughput)
    twin: aalshav
    tracking: {segment_every: 2, background: video, history: 5000, centre: box}
  branhot:
    twin: branhot
    tracking: {background: video, history: 5000, centre: box}
  branpor:                   # slow ships (< 1.5 px/frame): segment every 2nd processed frame (throughput)
    twin: branpor
    tracking: {segment_every: 2, background: video, history: 5000, centre: box}
  rottpor:                   # slow ships (< 1.5 px/frame): segment every 2nd processed frame (throughput;
    twin: rottpor            # cam1 too since session 10: fps ratio 0.48 -> 0.59, switches 1.2 -> 1.4, recall 0.60 -> 0.64)
    tracking: {segment_every: 2, background: video, history: 5000, centre: box}
  texair:
    twin: texair
    cameras:                 # tracker per camera: tiny distant jets in cam0, fast big ones in the 10x zoom
      cam0: {tracking: {scale: 0.5, open_px: 0, min_area: 4, method: gauss}}  # gauss: a tenth of MOG2 cost, same accuracy here
      cam1: {tracking: {birth_gate_px: 150, gate_px: 60, centre: box}}
  lauwhav:                   # slow ships: segment every 2nd processed frame; part tracks of one ship joined
    twin: lauwhav
    tracking: {segment_every: 2, group_px: 15, group_tol_px: 5, background: video, history: 5000, centre: box}
