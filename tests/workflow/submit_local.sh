#!/usr/bin/env bash
# A stand-in for sbatch/qsub in tests: run the Snakemake job script given as the last argument
# as a detached process in its own session, with a scrubbed environment (only PATH, HOME,
# PYTHONPATH and the cache location survive, as on a cluster node), in a fresh temp dir.
# Prints the job id, like sbatch --parsable. State lives in $W3D_JOBS_DIR/<id>.{out,rc}.
set -euo pipefail
jobscript="${@: -1}"
dir="${W3D_JOBS_DIR:?set W3D_JOBS_DIR}"
mkdir -p "$dir"
id="local-$$-$RANDOM"
node_tmp=$(mktemp -d)
setsid env -i PATH="$PATH" HOME="$HOME" PYTHONPATH="${PYTHONPATH:-}" TMPDIR="$node_tmp" \
  SNAKEMAKE_OUTPUT_CACHE="${SNAKEMAKE_OUTPUT_CACHE:-}" OMP_NUM_THREADS=1 \
  bash -c 'cd "$1" && bash "$2" > "$3.out" 2>&1; echo $? > "$3.rc.tmp" && mv "$3.rc.tmp" "$3.rc"' \
  _ "$node_tmp" "$jobscript" "$dir/$id" < /dev/null > /dev/null 2>&1 &
echo "$id"
