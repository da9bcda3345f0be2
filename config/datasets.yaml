# The nine default datasets: synthetic twins of the paper's Table 1 (Wu, Schindler, Albl),
# generated with exact ground truth by `webcam3d.synth` (rules/synth.smk).
# `tracking: {scene: <name>}` picks tracker settings for a kind of scene (scenes.tracking in
# config/config.yaml); keys beside it override the preset's:
#   ships             ships: background from the whole video, a long background memory, box centres
#   slow_ships        ships moving less than one low-res pixel per frame: as ships, segmenting
#                     every 2nd processed frame
#   crowd             dense pedestrian crowds: detection on every frame, merged blobs split
#   distant_aircraft  planes of a few pixels: finer background subtraction, no opening, small blobs
datasets:
  croatia: {twin: croatia}
  newyork:                   # ships and planes
    twin: newyork
    # small ships break into bow and stern blobs: their part tracks are joined (group_px),
    # parts that still swap bow and stern are dropped as duplicates of a longer track
    # (dup_px), and pieces are joined across longer gaps (link_gap)
    tracking: {scene: ships, group_px: 15, group_tol_px: 10, dup_px: 15, link_gap: 60}
    cameras:                 # distant planes in the wide cam1, moving less than one low-res pixel
                             # per frame: segment every 3rd processed frame
      cam1: {tracking: {scene: distant_aircraft, segment_every: 3}}
  timesq:                    # a dense pedestrian crowd
    twin: timesq
    tracking: {scene: crowd}
  aalshav:
    twin: aalshav
    tracking: {scene: slow_ships}
  branhot:
    twin: branhot
    tracking: {scene: ships}
  branpor:
    twin: branpor
    tracking: {scene: slow_ships}
  rottpor:
    twin: rottpor
    tracking: {scene: slow_ships}
  texair:
    twin: texair
    cameras:                 # tracker per camera: tiny distant jets in cam0, fast big ones in the 10x zoom
      cam0: {tracking: {scene: distant_aircraft}}
      cam1: {tracking: {birth_gate_px: 150, gate_px: 60, centre: box}}
  lauwhav:                   # slow ships whose part tracks are joined
    twin: lauwhav
    tracking: {scene: slow_ships, group_px: 15, group_tol_px: 5}
