from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from webcam3d.cache import ENVVAR, check_writable, setup_output_cache


@pytest.fixture(autouse=True)
def clean_env(monkeypatch):
    monkeypatch.delenv(ENVVAR, raising=False)


def test_default_location_under_workdir(tmp_path):
    p = Path(setup_output_cache(tmp_path))
    assert p == (tmp_path / ".cache/snakemake").resolve() and p.is_dir()
    assert os.environ[ENVVAR] == str(p)


def test_relative_location_made_absolute(tmp_path, monkeypatch):
    monkeypatch.setenv(ENVVAR, "some/cache")
    p = Path(setup_output_cache(tmp_path))
    assert p.is_absolute() and p == (tmp_path / "some/cache").resolve()


def test_user_location_kept(tmp_path, monkeypatch):
    monkeypatch.setenv(ENVVAR, str(tmp_path / "mine"))
    assert setup_output_cache(tmp_path / "elsewhere") == str(tmp_path / "mine")


def test_storage_uri_left_alone(tmp_path, monkeypatch):
    monkeypatch.setenv(ENVVAR, "s3://bucket/cache")
    assert setup_output_cache(tmp_path) == "s3://bucket/cache"
    assert os.environ[ENVVAR] == "s3://bucket/cache"


def _readonly(path):
    path.mkdir()
    if subprocess.run(["mount", "--bind", "-o", "ro", str(path), str(path)], capture_output=True).returncode:
        os.chmod(path, 0o555)
        if os.access(path, os.W_OK):
            pytest.skip("cannot make a read-only directory here (root without mount rights)")
        return lambda: os.chmod(path, 0o755)
    return lambda: subprocess.run(["umount", str(path)], capture_output=True)


def test_unusable_location_warns_and_disables(tmp_path):
    undo = _readonly(tmp_path / "ro")
    try:
        with pytest.warns(UserWarning, match="output cache not usable"):
            assert setup_output_cache(tmp_path / "ro") is None
        assert ENVVAR not in os.environ
        with pytest.raises(OSError, match="output directory is not writable"):
            check_writable(tmp_path / "ro")
    finally:
        undo()
    assert check_writable(tmp_path) == tmp_path.resolve()
