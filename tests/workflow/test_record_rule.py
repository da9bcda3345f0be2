"""Rule `record`: a `recordings:` entry -> recordings/{name}/ ; forcing it again never records
over what exists."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from smk import snakemake  # noqa: E402


def test_record_rule_and_no_overwrite(tmp_path, tiny_videos):
    cfg = tmp_path / "rec.yaml"
    cfg.write_text(f'recordings:\n  demo: {{url: "{tiny_videos[0].resolve().as_uri()}", duration: 8, segment: 2}}\n')
    wd = tmp_path / "wd"
    wd.mkdir()
    snakemake(wd, "--cores", "1", "--configfile", str(cfg), "--", "recordings/demo/recorded.json")
    rec = wd / "recordings/demo"
    meta = json.loads((rec / "recording.json").read_text())
    assert meta["status"] == "ok" and meta["frames"] == 40 and len(meta["segments"]) >= 2
    before = {p.name: p.read_bytes() for p in (rec / "segments").iterdir()}
    forced = snakemake(wd, "--cores", "1", "--configfile", str(cfg), "-F", "--", "recordings/demo/recorded.json", check=False)
    assert forced.returncode != 0 and "already holds a recording" in forced.log
    assert {p.name: p.read_bytes() for p in (rec / "segments").iterdir()} == before
    assert json.loads((rec / "recording.json").read_text())["started"] == meta["started"]


def test_bad_recording_url_stops_before_any_job(tmp_path):
    cfg = tmp_path / "rec.yaml"
    cfg.write_text('recordings:\n  demo: {url: "ftp://cam.example/live", duration: 8}\n')
    proc = snakemake(tmp_path, "-n", "--configfile", str(cfg), "--", "recordings/demo/recorded.json", check=False)
    lines = [ln for ln in proc.log.splitlines() if ln.strip() and not ln.startswith("Using workflow")]
    assert proc.returncode != 0 and len(lines) == 1 and "recordings.demo.url" in lines[0], lines
