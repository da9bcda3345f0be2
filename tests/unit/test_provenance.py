"""The code hash of a rule script: the webcam3d modules it reaches through imports."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from webcam3d import provenance as pv

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = REPO / "workflow" / "scripts"


def make_package(tmp_path: Path, files: dict[str, str]) -> Path:
    """A package `webcam3d` under tmp_path/src with the given {relative path: source}."""
    root = tmp_path / "src" / "webcam3d"
    for rel, text in {"__init__.py": "", **files}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


def reached(script: Path, root: Path) -> list[str]:
    return [f.relative_to(root).as_posix() for f in pv.reached_files(script, root)]


def test_module_file_module_package_and_missing(tmp_path):
    root = make_package(tmp_path, {"io.py": "", "sync/__init__.py": "", "sync/search.py": ""})
    assert pv.module_file("webcam3d", root) == root / "__init__.py"
    assert pv.module_file("webcam3d.io", root) == root / "io.py"
    assert pv.module_file("webcam3d.sync", root) == root / "sync/__init__.py"
    assert pv.module_file("webcam3d.sync.search", root) == root / "sync/search.py"
    assert pv.module_file("webcam3d.nope", root) is None
    assert pv.module_file("numpy", root) is None


def test_a_package_wins_over_a_module_of_the_same_name(tmp_path):
    root = make_package(tmp_path, {"tracking.py": "", "tracking/__init__.py": ""})
    assert pv.module_file("webcam3d.tracking", root) == root / "tracking/__init__.py"


def test_every_import_form(tmp_path):
    root = make_package(tmp_path, {
        "io.py": "import numpy as np\n",
        "camera.py": "from webcam3d import geometry\n",
        "geometry.py": "",
        "schemas.py": "",
        "frames.py": "def f():\n    import webcam3d.schemas as s\n",  # inside a function
        "calib/__init__.py": "from webcam3d.calib.stage import run\n",
        "calib/stage.py": "from . import single\nfrom .two import solve\n\ndef run():\n    pass\n",
        "calib/single.py": "from ..camera import Camera\n",
        "calib/two.py": "def solve():\n    from webcam3d.io import read_json\n",
        "unused.py": "",
    })
    script = tmp_path / "script.py"
    script.write_text("import logging\nfrom webcam3d import calib, frames\n")
    assert reached(script, root) == [
        "__init__.py", "calib/__init__.py", "calib/single.py", "calib/stage.py", "calib/two.py",
        "camera.py", "frames.py", "geometry.py", "io.py", "schemas.py",
    ]


def test_from_package_import_name_that_is_no_module(tmp_path):
    root = make_package(tmp_path, {"sync.py": "CONST = 1\n", "io.py": ""})
    script = tmp_path / "script.py"
    script.write_text("from webcam3d.sync import CONST\nfrom webcam3d import __version__\n")
    assert reached(script, root) == ["__init__.py", "sync.py"]


def test_a_module_split_into_a_package_is_followed(tmp_path):
    script = tmp_path / "script.py"
    script.write_text("from webcam3d import tracking\n")
    flat = make_package(tmp_path / "a", {"tracking.py": "from webcam3d import io\n", "io.py": ""})
    assert reached(script, flat) == ["__init__.py", "io.py", "tracking.py"]
    split = make_package(tmp_path / "b", {
        "tracking/__init__.py": "from webcam3d.tracking.conf import TrackerConf\nfrom .video import main\n",
        "tracking/conf.py": "", "tracking/video.py": "from webcam3d import io\n", "io.py": "",
    })
    assert reached(script, split) == [
        "__init__.py", "io.py", "tracking/__init__.py", "tracking/conf.py", "tracking/video.py"]


def test_relative_import_above_the_package_is_ignored(tmp_path):
    root = make_package(tmp_path, {"a.py": "from ... import x\n"})
    script = tmp_path / "script.py"
    script.write_text("from . import helper\nimport webcam3d.a\n")  # a script is in no package
    assert reached(script, root) == ["__init__.py", "a.py"]


def test_hash_follows_reached_files_only(tmp_path):
    root = make_package(tmp_path, {"a.py": "from webcam3d import b\n", "b.py": "X = 1\n", "c.py": ""})
    script = tmp_path / "script.py"
    script.write_text("from webcam3d import a\n")
    h = pv.code_for(script, root)
    (root / "c.py").write_text("# not reached\n")
    assert pv.code_for(script, root) == h
    (root / "b.py").write_text("X = 2\n")  # reached only through a
    changed = pv.code_for(script, root)
    assert changed != h
    (root / "b.py").write_text("X = 1\n")
    assert pv.code_for(script, root) == h
    (root / "a.py").write_text("from webcam3d import b, c\n")  # a new import is followed
    assert "c.py" in reached(script, root) and pv.code_for(script, root) != h


def test_hash_does_not_depend_on_where_the_repository_lies(tmp_path):
    root = make_package(tmp_path / "one", {"a.py": "from . import b\n", "b.py": ""})
    shutil.copytree(tmp_path / "one", tmp_path / "two")
    script = tmp_path / "script.py"
    script.write_text("import webcam3d.a\n")
    assert pv.code_for(script, root) == pv.code_for(script, tmp_path / "two/src/webcam3d")


@pytest.mark.parametrize("script", sorted(SCRIPTS.glob("*.py")), ids=lambda p: p.name)
def test_every_rule_script_reaches_what_it_imports(script):
    files, names = pv.reached_files(script), pv.imported_modules(script)
    assert (pv.SRC / "__init__.py" in files) == bool(names)
    for name in names:
        assert pv.module_file(name) in files
    assert len(pv.code_for(script)) == 16
