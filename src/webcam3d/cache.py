"""Between-workflow output cache (Snakemake `cache: True` + `--cache`) set up by default.

Snakemake stores the outputs of cached rules under SNAKEMAKE_OUTPUT_CACHE, keyed by a hash of
the rule's script, params (our `code` param carries the hash of the library modules the
script imports, see webcam3d.provenance), input files not made by the workflow, and the same
hash of every upstream job. Without that variable `--cache` only warns and caches nothing, so
the workflow sets it, at parse time, to `<working directory>/.cache/snakemake` unless the user
chose a location. Library code; called from rules/common.smk (no snakemake import here).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

ENVVAR = "SNAKEMAKE_OUTPUT_CACHE"
DEFAULT = Path(".cache") / "snakemake"


def setup_output_cache(workdir: str | Path) -> str | None:
    """Make SNAKEMAKE_OUTPUT_CACHE an absolute, existing, writable directory; return its value.

    Returns None (with a warning, and the variable unset, so `--cache` only warns) when the
    directory cannot be created or written, e.g. a read-only working directory.
    Unset -> <workdir>/.cache/snakemake. Relative -> made absolute against workdir (cached
    outputs are symlinks into the cache, so the target must be absolute). Storage URIs
    (containing "://") are left alone for Snakemake's storage plugins.
    """
    value = os.environ.get(ENVVAR, "")
    if "://" in value:
        return value
    path = Path(value) if value else DEFAULT
    if not path.is_absolute():
        path = Path(workdir).resolve() / path
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".write-test-{os.getpid()}"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        warnings.warn(f"{path}: output cache not usable ({exc.strerror}); running without the cache "
                      f"(set {ENVVAR} to a writable directory)", stacklevel=2)
        os.environ.pop(ENVVAR, None)
        return None
    os.environ[ENVVAR] = str(path)
    return str(path)


def check_writable(workdir: str | Path) -> Path:
    """Raise OSError with a one-line reason when results cannot be written under `workdir`
    (read-only file system, no permission), before any job starts."""
    workdir = Path(workdir).resolve()
    probe = workdir / f".webcam3d-write-test-{os.getpid()}"
    try:
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise OSError(f"{workdir}: output directory is not writable ({exc.strerror}); "
                      "run from (or pass --directory) a writable directory") from None
    return workdir
