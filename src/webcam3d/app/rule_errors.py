"""A problem with the user's data found inside a workflow job is one line, not a traceback.

Every rule adapter (workflow/scripts/*.py) calls `one_line_input_errors()` once logging is set
up: an InputError that ends the job is written to the job's log and to stderr as
`webcam3d: <file>: <problem>`, and the job exits with status 1; any other exception (a bug)
keeps Python's traceback."""

from __future__ import annotations

import logging
import sys

from webcam3d.io import InputError


def one_line_input_errors() -> None:
    """Install the hook for this process (the job's Python process)."""
    previous = sys.excepthook

    def hook(kind, exc, tb):
        if not issubclass(kind, InputError):
            return previous(kind, exc, tb)
        logging.getLogger("webcam3d").error("%s", exc)
        print(f"webcam3d: {exc}", file=sys.stderr)

    sys.excepthook = hook
