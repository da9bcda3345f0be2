# Ingest: record the live streams listed under `recordings:` in the config into
# recordings/{name}/ (mp4 segments + per-frame wall-clock times, webcam3d.record).
# A recording is irreplaceable user data, so Snakemake never owns (and never deletes) it: the
# declared output is only the marker recorded.json; segments/, timestamps.* and recording.json
# beside it are not outputs. Forcing the rule again (-F/-R, even as root, who ignores the
# write protection) fails with "already holds a recording" instead of recording over it.
# Not part of `all`: ask for it, e.g. with `recordings: {harbour: {url: ..., duration: 600}}`
# in my.yaml:   snakemake --cores 1 --configfile my.yaml recordings/harbour/recorded.json


rule record:
    output:
        protected("recordings/{name}/recorded.json"),
    log:
        "logs/record/{name}.log",
    wildcard_constraints:
        name="[A-Za-z0-9_-]+",
    params:
        entry=recording_entry,
    script:
        "../workflow/scripts/record.py"


rule recordings:
    input:
        recording_targets(),
