#!/usr/bin/env bash
# Status command for submit_local.sh: prints running, success or failed for a job id.
dir="${W3D_JOBS_DIR:?set W3D_JOBS_DIR}"
rc_file="$dir/$1.rc"
if [ ! -f "$rc_file" ]; then echo running
elif [ "$(cat "$rc_file")" = 0 ]; then echo success
else echo failed
fi
