# Default workflow profile: `snakemake --workflow-profile workflow/profiles/default ...`
# (the README's commands pass it; Snakemake only auto-discovers profiles/default next to the
# Snakefile, and the client's layout keeps profiles under workflow/).
#
# cache: every rule that declares `cache: True` (twins, tracking, learned matching,
# reconstruction) is stored in and restored from the output cache, keyed by a hash of its
# script, params (including the library-code hash `code`), external inputs and upstream
# jobs. The cache lives in $SNAKEMAKE_OUTPUT_CACHE, or .cache/snakemake in the working
# directory when that is unset (rules/common.smk sets it up, webcam3d.cache).
cache: []
# rerun jobs whose code, params, input set or software changed, not only newer inputs
rerun-triggers: [mtime, params, input, software-env, code]
# on an interrupted run, redo the incomplete jobs instead of stopping
rerun-incomplete: true
show-failed-logs: true
printshellcmds: true
