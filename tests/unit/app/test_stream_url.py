"""Stream URLs: validation, redaction, credentials from the URL, the environment or a file."""

from __future__ import annotations

import pytest

from webcam3d.app.stream_url import (
    entry_url,
    has_credentials,
    hide_url_credentials,
    read_credentials,
    redact_url,
    url_credentials,
    validate_url,
    with_credentials,
)
from webcam3d.io import InputError


@pytest.mark.parametrize(
    "url,msg",
    [
        ("ftp://example.com/x.mp4", "unsupported URL scheme 'ftp'"),
        ("/tmp/video.mp4", "unsupported URL scheme '(none)'"),
        ("C:/video.mp4", "file:///absolute/path"),
        ("http:///nohost", "no host"),
        ("http://example.com/a b", "whitespace"),
        ("http://x/;rm%20-rf%20~&$(id)", None),  # odd but harmless: it is never given to a shell
        ("", "empty"),
        ("file:///does/not/exist.mp4", "does not exist"),
        ("concat:a.mp4|b.mp4", "unsupported URL scheme"),
    ],
)
def test_validate_url(url, msg):
    if msg is None:
        assert validate_url(url) == url
    else:
        with pytest.raises(InputError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            validate_url(url)


def test_redact_url():
    assert redact_url("rtsp://user:secret@cam.example:554/live") == "rtsp://cam.example:554/live"
    assert redact_url("http://cam/x") == "http://cam/x"


def test_credentials_round_trip_through_the_environment():
    url = "rtsp://admin:p%40ss:w0rd@cam.example:554/live?x=1"
    assert has_credentials(url) and not has_credentials("rtsp://cam.example/live")
    assert url_credentials(url) == "admin:p@ss:w0rd"
    assert with_credentials(redact_url(url), url_credentials(url)) == url
    assert with_credentials("http://cam/x", "user") == "http://user@cam/x"
    with pytest.raises(InputError, match="holds credentials already") as exc:
        with_credentials(url, "a:b")
    assert "p%40ss" not in str(exc.value)


def test_read_credentials(tmp_path):
    env = {"CAM": "u:secret"}
    assert read_credentials(None, None, env) is None
    assert read_credentials("CAM", None, env) == "u:secret"
    (tmp_path / "creds").write_text("u:from-file\nignored\n")
    assert read_credentials(None, tmp_path / "creds", env) == "u:from-file"
    with pytest.raises(InputError, match="CAM2 is not set"):
        read_credentials("CAM2", None, env)
    with pytest.raises(InputError, match="cannot read credentials file"):
        read_credentials(None, tmp_path / "missing", env)
    (tmp_path / "empty").write_text("")
    with pytest.raises(InputError, match="empty"):
        read_credentials(None, tmp_path / "empty", env)
    with pytest.raises(InputError, match="not both"):
        read_credentials("CAM", tmp_path / "creds", env)


def test_hide_url_credentials_moves_them_into_the_environment():
    environ: dict[str, str] = {}
    entry = {"url": "rtsp://user:pw@10.0.0.5/stream1", "duration": 5}
    hide_url_credentials("camA", entry, environ)
    assert entry == {"url": "rtsp://10.0.0.5/stream1", "duration": 5, "credentials_env": "WEBCAM3D_CREDENTIALS_camA"}
    assert environ == {"WEBCAM3D_CREDENTIALS_camA": "user:pw"}
    assert entry_url(entry, environ) == "rtsp://user:pw@10.0.0.5/stream1"
    plain = {"url": "http://cam/x", "duration": 5}
    hide_url_credentials("camB", plain, environ)
    assert plain == {"url": "http://cam/x", "duration": 5} and entry_url(plain, environ) == "http://cam/x"
    with pytest.raises(InputError, match="recordings.camC: credentials both in the url and"):
        hide_url_credentials("camC", {"url": "http://u:p@cam/x", "credentials_file": "f"}, environ)


def test_messages_never_show_credentials():
    for url in ("ftp://u:hidden@cam/x", "file://u:hidden@host/x.mp4", "http://u:hidden@/x", "http://u:hidden@cam/a b"):
        with pytest.raises(InputError) as exc:
            validate_url(url)
        assert "hidden" not in str(exc.value), str(exc.value)
