"""A job that fails on the user's data says so in one line; a bug keeps its traceback."""
from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import logging, sys
logging.basicConfig(filename=sys.argv[1], level=logging.INFO)
from webcam3d.app.rule_errors import one_line_input_errors
from webcam3d.io import InputError
one_line_input_errors()
raise {kind}("cam0.mp4: only 3 of 60 sampled frames could be decoded")
"""


def _run(tmp_path, kind):
    log = tmp_path / "job.log"
    p = subprocess.run([sys.executable, "-c", SCRIPT.format(kind=kind), str(log)], capture_output=True, text=True)
    return p, log.read_text()


def test_input_error_is_one_line_on_stderr_and_in_the_log(tmp_path):
    p, log = _run(tmp_path, "InputError")
    assert p.returncode == 1
    assert p.stderr.strip().splitlines() == ["webcam3d: cam0.mp4: only 3 of 60 sampled frames could be decoded"]
    assert "only 3 of 60 sampled frames" in log and "Traceback" not in p.stderr + log


def test_any_other_exception_keeps_its_traceback(tmp_path):
    p, _ = _run(tmp_path, "ValueError")
    assert p.returncode == 1 and "Traceback" in p.stderr and "ValueError: cam0.mp4" in p.stderr


def test_every_rule_script_installs_the_hook():
    from pathlib import Path

    scripts = sorted((Path(__file__).resolve().parents[3] / "workflow" / "scripts").glob("*.py"))
    assert len(scripts) >= 18
    assert [s.name for s in scripts if "\none_line_input_errors()\n" not in s.read_text()] == []
