"""Rule `record`: a `recordings:` entry -> recordings/{name}/ ; forcing it again never records
over what exists; credentials never reach a file; a recording without frames fails the rule."""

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


def test_credentials_never_reach_a_file_and_a_failed_recording_fails(tmp_path):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit" / "app"))
    from mjpeg_server import MJPEGServer

    srv = MJPEGServer(fps=15).start()
    host = srv.url.removeprefix("http://")
    cfg = tmp_path / "rec.yaml"
    cfg.write_text(
        "recordings:\n"
        f'  camA: {{url: "http://admin:UrlPw-31337@{host}", duration: 2, segment: 1}}\n'
        f'  camC: {{url: "{srv.url}", duration: 2, credentials_env: TEST_CAM_C}}\n'
        '  camB: {url: "rtsp://user:RtspPw-4242@127.0.0.1:9/x", duration: 2, reconnect_wait: 0.5}\n'
    )
    wd = tmp_path / "wd"
    wd.mkdir()
    run = ("--cores", "1", "--configfile", str(cfg), "--skip-script-cleanup")
    try:
        ok = snakemake(wd, *run, "--", "recordings/camA/recorded.json", "recordings/camC/recorded.json",
                       extra_env={"TEST_CAM_C": "viewer:EnvPw-2718"})
    finally:
        srv.stop()
    failed = snakemake(wd, *run, "--", "recordings/camB/recorded.json", check=False)
    assert failed.returncode != 0 and "webcam3d: recording camB failed (0 frames)" in failed.log
    assert not (wd / "recordings/camB/recorded.json").exists()
    for cam in ("camA", "camC"):
        meta = json.loads((wd / f"recordings/{cam}/recording.json").read_text())
        assert meta["status"] == "ok" and meta["frames"] > 10 and meta["credentials"] is True
        assert meta["url"] == srv.url
    assert json.loads((wd / "recordings/camB/recording.json").read_text())["credentials"] is True
    files = [p for p in wd.rglob("*") if p.is_file()]
    assert any(".snakemake/metadata" in str(p) for p in files) and any(".snakemake/scripts" in str(p) for p in files)
    leaks = [str(p.relative_to(wd)) for p in files for pw in (b"UrlPw-31337", b"EnvPw-2718", b"RtspPw-4242")
             if pw in p.read_bytes()]
    assert leaks == []
    assert not [pw for pw in ("UrlPw", "EnvPw", "RtspPw") if pw in ok.log + failed.log]
