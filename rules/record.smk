# Ingest: record the live streams listed under `recordings:` in the config into
# recordings/{name}/ (MJPEG segments + per-frame wall-clock times, webcam3d.app.record).
# A recording is irreplaceable user data, so Snakemake never owns (and never deletes) it: the
# declared output is only the marker recorded.json; segments/, timestamps.* and recording.json
# beside it are not outputs. Forcing the rule again (-F/-R, even as root, who ignores the
# write protection) fails with "already holds a recording" instead of recording over it.
# A recording that receives no frame fails the rule.
# Not part of `all`: ask for it, e.g. with `recordings: {harbour: {url: ..., duration: 600}}`
# in my.yaml:   snakemake --cores 1 --configfile my.yaml recordings/harbour/recorded.json
import os
import sys

from webcam3d.app.stream_url import hide_url_credentials
from webcam3d.io import InputError

# Credentials never become a param (Snakemake stores params under .snakemake/): a user:password
# written in a URL moves into this process's environment, which the rule's script inherits, and
# the entry names that variable as its credentials_env.
try:
    for _name, _entry in config.get("recordings", {}).items():
        hide_url_credentials(_name, _entry, os.environ)
except InputError as exc:
    sys.exit(f"webcam3d: configuration error: {exc}")


rule record:
    output:
        protected("recordings/{name}/recorded.json"),
    log:
        "logs/record/{name}.log",
    wildcard_constraints:
        name="[A-Za-z0-9_-]+",
    conda:
        "../envs/webcam3d.yaml"
    params:
        entry=recording_entry,
        code=script_code("record.py"),
    script:
        "../workflow/scripts/record.py"


rule recordings:
    input:
        recording_targets(),
    conda:
        "../envs/webcam3d.yaml"
