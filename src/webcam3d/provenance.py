"""Code provenance for rerun triggers: Snakemake notices edits to a rule's script but not to
the library modules that script imports, so every rule takes `code_version(...)` as a param."""

from __future__ import annotations

import hashlib
from pathlib import Path

SRC = Path(__file__).resolve().parent


def code_version(*modules: str) -> str:
    """Short hash of the sources of the named webcam3d modules or subpackages, e.g.
    code_version("synth", "io", "camera"). A subpackage contributes all its .py files."""
    h = hashlib.sha256()
    for name in sorted(set(modules)):
        base = SRC.joinpath(*name.split("."))
        files = sorted(base.rglob("*.py")) if base.is_dir() else [base.with_suffix(".py")]
        if not files or not all(f.is_file() for f in files):
            raise ValueError(f"code_version: no module webcam3d.{name} under {SRC}")
        for f in files:
            h.update(str(f.relative_to(SRC)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]
