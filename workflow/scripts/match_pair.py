"""Rule adapter: tentative matches of one camera pair with one matcher family."""
import logging

from webcam3d import io, matching, schemas
from webcam3d.frames import sample_indices
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
inp, n_extra = snakemake.input, snakemake.params.extra_frames
extra = []
if n_extra and "video_a" in inp.keys():
    fa, fb = (io.read_table(p, schemas.FRAMES)["frame"].to_numpy() for p in (inp.frames_a, inp.frames_b))
    pick = [fr[sample_indices(len(fr), n_extra + 2)[1:-1]] for fr in (fa, fb)]
    imgs = [dict(io.iter_frames(v, set(p.tolist()))) for v, p in zip((inp.video_a, inp.video_b), pick)]
    extra = [(imgs[0][ja], imgs[1][jb]) for ja, jb in zip(pick[0], pick[1]) if ja in imgs[0] and jb in imgs[1]]
conf = snakemake.params.conf | {"threads": snakemake.threads}
matching.main(conf, inp.a, inp.b, snakemake.output.matches, snakemake.output.info, extra_pairs=extra)
