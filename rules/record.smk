# Ingest: record the live streams listed under `recordings:` in the config into
# recordings/{name}/ (mp4 segments + per-frame wall-clock times, webcam3d.record).
# A recording is irreplaceable user data: the output is protected, so Snakemake never deletes
# or re-records it (remove it by hand to record again). Not part of `all`: ask for it, e.g.
#   snakemake --cores 2 --config 'recordings={harbour: {url: "http://cam/x.mjpg", duration: 600}}' \
#       recordings/harbour


def recording_entry(wc):
    return config.get("recordings", {})[wc.name]


rule record:
    output:
        protected(directory("recordings/{name}")),
    params:
        entry=recording_entry,
    wildcard_constraints:
        name="[A-Za-z0-9_-]+",
    log:
        "logs/record/{name}.log",
    script:
        "../workflow/scripts/record.py"


rule recordings:
    input:
        expand("recordings/{name}", name=config.get("recordings", {})),
