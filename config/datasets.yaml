# The nine default datasets: synthetic twins of the paper's Table 1 (Wu, Schindler, Albl),
# generated with exact ground truth by `webcam3d.synth` (rules/synth.smk).
datasets:
  croatia: {twin: croatia}
  newyork:
    twin: newyork
    cameras:                 # distant planes of a few pixels in the wide cam1: finer detection
      cam1: {tracking: {scale: 0.5, open_px: 0, min_area: 4, segment_every: 3}}  # slow (< 1 px/frame), 4x the pixels: segment every 3rd processed frame
  timesq:                    # detections on every frame: with detect_every 2 (interpolated crowd positions)
    twin: timesq             # the recommended SO's 3D trajectory error was 3.3 %, with 1 it is 0.30 %
    tracking: {detect_every: 1}
  aalshav:                   # slow ships (< 1.5 px/frame): segment every 2nd processed frame (throughput)
    twin: aalshav
    tracking: {segment_every: 2}
  branhot: {twin: branhot}
  branpor:                   # slow ships (< 1.5 px/frame): segment every 2nd processed frame (throughput)
    twin: branpor
    tracking: {segment_every: 2}
  rottpor:                   # slow ships (< 1.5 px/frame): segment every 2nd processed frame (throughput)
    twin: rottpor
    tracking: {segment_every: 2}
    cameras:                 # not in cam1: its ID switches rose (5.4 -> 7.3 per track), its throughput was met
      cam1: {tracking: {segment_every: 1}}
  texair:
    twin: texair
    cameras:                 # tracker per camera: tiny distant jets in cam0, fast big ones in the 10x zoom
      cam0: {tracking: {scale: 0.5, open_px: 0, min_area: 4, method: gauss}}  # gauss: a tenth of MOG2 cost, same accuracy here
      cam1: {tracking: {birth_gate_px: 150, gate_px: 60, centre: box}}
  lauwhav:                   # slow ships: segment every 2nd processed frame; part tracks of one ship joined
    twin: lauwhav
    tracking: {segment_every: 2, group_px: 15, group_tol_px: 5}
