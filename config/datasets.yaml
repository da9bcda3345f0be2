# The nine default datasets: synthetic twins of the paper's Table 1 (Wu, Schindler, Albl),
# generated with exact ground truth by `webcam3d.synth` (rules/synth.smk).
datasets:
  croatia: {twin: croatia}
  newyork:
    twin: newyork
    cameras:                 # distant planes of a few pixels in the wide cam1: finer detection
      cam1: {tracking: {scale: 0.5, open_px: 0, min_area: 4}}
  timesq:                    # detections on every frame: with detect_every 2 (interpolated crowd positions)
    twin: timesq             # the recommended SO's 3D trajectory error was 3.3 %, with 1 it is 0.30 %
    tracking: {detect_every: 1}
  aalshav: {twin: aalshav}
  branhot: {twin: branhot}
  branpor: {twin: branpor}
  rottpor: {twin: rottpor}
  texair:
    twin: texair
    cameras:                 # tracker per camera: tiny distant jets in cam0, fast big ones in the 10x zoom
      cam0: {tracking: {scale: 0.5, open_px: 0, min_area: 4, method: gauss}}  # gauss: a tenth of MOG2 cost, same accuracy here
      cam1: {tracking: {birth_gate_px: 150, gate_px: 60, centre: box}}
  lauwhav: {twin: lauwhav}
