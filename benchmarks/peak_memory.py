"""Peak resident memory of every workflow job, by rule script, while a command runs.

    python benchmarks/peak_memory.py --out logs/peak_memory.csv -- \
        .venv/bin/snakemake --workflow-profile workflow/profiles/default --cores 2 results/all_datasets

Snakemake runs each `script:` job as `python .snakemake/scripts/tmpXXXX.<script>.py`; the
command's process tree is sampled every `--interval` seconds and the largest resident set
(the job's process and its children) is kept per job and summarised per script: jobs, median
and maximum peak (MB). Sampling can miss a spike shorter than the interval, so the figures are
lower bounds; `resources: mem_mb` (rules/common.smk MEM_MB) are set above the maxima.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil

SCRIPT = re.compile(r"\.snakemake/scripts/tmp[^.\s]*\.(\w+)\.py")


def _job_rss(root: psutil.Process) -> dict[int, tuple[str, int]]:
    """{pid: (script, rss of the job process and its children, bytes)} of the running jobs."""
    out = {}
    for p in [root, *root.children(recursive=True)]:
        try:
            m = SCRIPT.search(" ".join(p.cmdline()))
            if not m:
                continue
            rss = p.memory_info().rss + sum(c.memory_info().rss for c in p.children(recursive=True))
            out[p.pid] = (m.group(1), rss)
        except psutil.Error:  # the job ended between listing and reading
            continue
    return out


def sample(cmd: list[str], interval: float) -> tuple[int, pd.DataFrame]:
    """Run cmd; returns (exit status, one row per job: script, pid, peak_mb)."""
    proc = subprocess.Popen(cmd)
    root = psutil.Process(proc.pid)
    peaks: dict[int, tuple[str, int]] = {}
    while proc.poll() is None:
        for pid, (script, rss) in _job_rss(root).items():
            peaks[pid] = (script, max(rss, peaks.get(pid, (script, 0))[1]))
        time.sleep(interval)
    rows = [{"script": s, "pid": pid, "peak_mb": rss / 2**20} for pid, (s, rss) in peaks.items()]
    return proc.returncode, pd.DataFrame(rows, columns=["script", "pid", "peak_mb"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="CSV of the per-job peaks")
    ap.add_argument("--interval", type=float, default=0.5, help="seconds between samples")
    ap.add_argument("cmd", nargs=argparse.REMAINDER, help="the command, after --")
    args = ap.parse_args()
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    rc, jobs = sample(cmd, args.interval)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    jobs.to_csv(args.out, index=False)
    summary = jobs.groupby("script").peak_mb.agg(jobs="count", median="median", max="max").round(0)
    print(summary.sort_values("max", ascending=False).to_string())
    return rc


if __name__ == "__main__":
    sys.exit(main())
