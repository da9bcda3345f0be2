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
from pathlib import Path

ENVVAR = "SNAKEMAKE_OUTPUT_CACHE"
DEFAULT = Path(".cache") / "snakemake"


def setup_output_cache(workdir: str | Path) -> Path:
    """Make SNAKEMAKE_OUTPUT_CACHE an absolute, existing, writable directory and return it.

    Unset -> <workdir>/.cache/snakemake. Relative -> made absolute against workdir (cached
    outputs are symlinks into the cache, so the target must be absolute). Storage URIs
    (containing "://") are left alone for Snakemake's storage plugins.
    """
    value = os.environ.get(ENVVAR, "")
    if "://" in value:
        return Path(value)
    path = Path(value) if value else DEFAULT
    if not path.is_absolute():
        path = Path(workdir).resolve() / path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"{path}: cannot create the output cache directory ({exc.strerror}); set {ENVVAR}") from exc
    if not os.access(path, os.W_OK):
        raise OSError(f"{path}: output cache directory is not writable; set {ENVVAR} to another directory")
    os.environ[ENVVAR] = str(path)
    return path
