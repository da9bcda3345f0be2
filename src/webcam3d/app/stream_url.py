"""Stream URLs for the recorder: validation, redaction, and credentials kept off the disk.

Credentials (`user:password`) come from the URL itself, from an environment variable or from a
file the user names; the recorder composes the full URL in memory only (`with_credentials`), and
what it writes or logs shows the URL without them (`redact_url`). In the workflow a URL's own
credentials move into the environment before the entry becomes a rule param
(`hide_url_credentials`), because params are stored under .snakemake/.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
from pathlib import Path
from urllib.parse import quote, unquote, urlsplit, urlunsplit

from webcam3d.io import InputError

ALLOWED_SCHEMES = ("http", "https", "rtsp", "file")
USERINFO_SAFE = "!$&'()*+,;=-._~"
"""Characters left as they are in a composed user or password (RFC 3986 userinfo; the password
keeps its colons too); every other non-alphanumeric character is percent-encoded."""


def validate_url(url: str) -> str:
    """Check a stream URL and return the string to give cv2.VideoCapture.

    Accepts http://, https://, rtsp:// (with a host) and file:// (an existing local file,
    returned as a plain path). Raises InputError with the reason otherwise; the message shows
    the URL without credentials.
    """
    if not isinstance(url, str) or not url.strip():
        raise InputError("stream URL is empty")
    if any(ord(c) < 32 or c in " \x7f" for c in url):
        raise InputError(f"{redact_url(url)!r}: URL contains whitespace or control characters")
    parts = urlsplit(url)
    scheme = parts.scheme.lower()
    if scheme not in ALLOWED_SCHEMES:
        hint = " (for a local file write file:///absolute/path)" if not scheme or len(scheme) == 1 else ""
        raise InputError(
            f"{redact_url(url)}: unsupported URL scheme {parts.scheme or '(none)'!r}; "
            f"use one of {', '.join(s + '://' for s in ALLOWED_SCHEMES)}{hint}"
        )
    if scheme == "file":
        if parts.netloc not in ("", "localhost"):
            raise InputError(f"{redact_url(url)}: file URLs must be local (file:///path)")
        path = Path(unquote(parts.path))
        if not path.is_file():
            raise InputError(f"{path}: video file does not exist")
        return str(path)
    if not parts.hostname:
        raise InputError(f"{redact_url(url)}: URL has no host")
    return url


def has_credentials(url: str) -> bool:
    """Whether the URL carries a user (and maybe a password)."""
    parts = urlsplit(url)
    return parts.username is not None or parts.password is not None


def redact_url(url: str) -> str:
    """The URL without user:password, for logs and metadata."""
    parts = urlsplit(url)
    if not has_credentials(url):
        return url
    host = parts.hostname or ""
    if parts.port:
        host += f":{parts.port}"
    return urlunsplit((parts.scheme, host, parts.path, parts.query, parts.fragment))


def url_credentials(url: str) -> str:
    """`user:password` of a URL, percent-decoded ("" when it has none)."""
    parts = urlsplit(url)
    if not has_credentials(url):
        return ""
    user = unquote(parts.username or "")
    return user if parts.password is None else f"{user}:{unquote(parts.password)}"


def with_credentials(url: str, credentials: str) -> str:
    """`url` with `credentials` ("user" or "user:password", split at the first colon) as its
    userinfo, each part percent-encoded. InputError when the URL has credentials already."""
    if has_credentials(url):
        raise InputError(f"{redact_url(url)}: the URL holds credentials already; give them in one place")
    parts = urlsplit(url)
    user, sep, password = credentials.partition(":")
    userinfo = quote(user, safe=USERINFO_SAFE) + (":" + quote(password, safe=USERINFO_SAFE + ":") if sep else "")
    return urlunsplit((parts.scheme, f"{userinfo}@{parts.netloc}", parts.path, parts.query, parts.fragment))


def read_credentials(env: str | None, file: str | Path | None, environ: Mapping[str, str]) -> str | None:
    """`user:password` from the environment variable `env` or the first line of `file` (at most
    one of them); None when neither is given. InputError when the source is missing or empty."""
    if env and file:
        raise InputError(f"credentials: give either the environment variable {env} or the file {file}, not both")
    if env:
        value = environ.get(env, "").strip()
        if not value:
            raise InputError(f"credentials: environment variable {env} is not set or empty (expected user:password)")
        return value
    if file:
        try:
            lines = Path(file).read_text().splitlines()
        except OSError as exc:
            raise InputError(f"{file}: cannot read credentials file ({exc.strerror})") from None
        if not lines or not lines[0].strip():
            raise InputError(f"{file}: credentials file is empty (expected user:password on its first line)")
        return lines[0].strip()
    return None


def entry_url(entry: Mapping, environ: Mapping[str, str]) -> str:
    """The URL to record for a `recordings:` entry: its url plus the credentials named by
    credentials_env or credentials_file, if any."""
    creds = read_credentials(entry.get("credentials_env"), entry.get("credentials_file"), environ)
    return entry["url"] if creds is None else with_credentials(entry["url"], creds)


def hide_url_credentials(name: str, entry: MutableMapping, environ: MutableMapping[str, str]) -> None:
    """Move the credentials of a `recordings:` entry's url into `environ` (variable
    WEBCAM3D_CREDENTIALS_<name>, named by the entry's credentials_env); the entry keeps the
    URL without them. Entries without URL credentials are left as they are."""
    url = entry.get("url")
    if not isinstance(url, str) or not has_credentials(url):
        return
    if entry.get("credentials_env") or entry.get("credentials_file"):
        raise InputError(
            f"recordings.{name}: credentials both in the url and in credentials_env/credentials_file; give them in one place"
        )
    var = f"WEBCAM3D_CREDENTIALS_{name}"
    environ[var] = url_credentials(url)
    entry["url"] = redact_url(url)
    entry["credentials_env"] = var
