"""Rule adapter: sample a camera's frames and write its background and camera facts."""
import logging

from webcam3d import frames, io, schemas

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
cam, out = snakemake.params.camera, snakemake.output
if cam.get("video"):
    table, background, info = frames.sample_video(cam["video"], frames.FramesConf.from_dict(snakemake.params.conf), cam.get("fps"))
else:
    tracks = io.read_supplied_tracks(cam["tracks"])
    table, background, info = frames.tracks_camera(tracks, cam["width"], cam["height"], cam["fps"])
io.write_table(table, out.frames, schemas.FRAMES)
io.write_image(background, out.background)
io.write_json(info | {"camera": snakemake.wildcards.cam, "source": cam.get("video") or cam["tracks"]}, out.camera)
