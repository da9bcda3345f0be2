"""Helpers for workflow tests: run Snakemake on the repository's Snakefile in a temporary
working directory, with the repository's own sources first on the path of every job, and
parse which jobs ran."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PROFILE = REPO / "workflow" / "profiles" / "default"


def env(repo: Path = REPO, **extra: str) -> dict:
    e = {k: v for k, v in os.environ.items() if k != "SNAKEMAKE_OUTPUT_CACHE"}
    e["PYTHONPATH"] = os.pathsep.join([str(repo / "src"), *filter(None, [os.environ.get("PYTHONPATH")])])
    e.setdefault("OMP_NUM_THREADS", "1")
    e.update(extra)
    return e


def snakemake(workdir: Path, *args: str, profile: Path | None = PROFILE, check: bool = True, timeout: int = 600,
              extra_env: dict | None = None, repo: Path = REPO) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "snakemake", "-s", str(repo / "Snakefile"), "--directory", str(workdir)]
    if profile is not None and repo != REPO:
        profile = repo / profile.relative_to(REPO)
    cmd += ["--workflow-profile", str(profile) if profile else "none"]
    proc = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=timeout,
                          env=env(repo, **(extra_env or {})), cwd=workdir)
    proc.log = proc.stdout + proc.stderr  # type: ignore[attr-defined]
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed ({proc.returncode}):\n{proc.log[-4000:]}")
    return proc


def copy_repo(dest: Path) -> Path:
    """The workflow's files (Snakefile, rules, workflow, config, envs, src) copied to `dest`."""
    import shutil

    dest.mkdir(parents=True)
    for name in ("Snakefile", "rules", "workflow", "config", "envs", "src"):
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, symlinks=True, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, dest / name)
    return dest


_JOB = re.compile(r"^(?:local)?rule (\w+):\s*$", re.M)


def jobs_run(log: str) -> list[tuple[str, str]]:
    """(rule, wildcards "k=v, ..." sorted by key) of every job Snakemake started, from its log."""
    out = []
    starts = [m for m in _JOB.finditer(log)]
    for i, m in enumerate(starts):
        block = log[m.end(): starts[i + 1].start() if i + 1 < len(starts) else len(log)]
        w = re.search(r"^\s+wildcards: (.*)$", block, re.M)
        wc = ", ".join(sorted(p.strip() for p in w.group(1).split(","))) if w else ""
        out.append((m.group(1), wc))
    return out


def cache_events(log: str) -> dict[str, list[str]]:
    """Output files moved into the cache (stored) and symlinked from it without a store
    right before (fetched, i.e. restored without running the job)."""
    stored = re.findall(r"Moving output file (\S+) to cache", log)
    linked = re.findall(r"Symlinking output file (\S+) from cache", log)
    return {"stored": stored, "fetched": [f for f in linked if f not in stored]}
