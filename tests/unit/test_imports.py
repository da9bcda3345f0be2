"""Import rules (AST scan, imports inside functions included): stage modules never import the
twin generator, the evaluation against ground truth or the reports; config does not reach
the generator at all."""

from __future__ import annotations

from pathlib import Path

import pytest

from webcam3d import provenance

SRC = provenance.SRC
FORBIDDEN = ("synth", "evaluation", "report")
NOT_STAGES = (*FORBIDDEN, "app", "cli.py", "record.py", "export.py")


def stage_modules() -> list[Path]:
    """Every module of src/webcam3d except the generator, evaluation, reports and front ends."""
    return sorted(f for f in SRC.rglob("*.py") if f.relative_to(SRC).parts[0] not in NOT_STAGES)


def forbidden_imports(path: Path, root: Path = SRC) -> list[str]:
    """The modules of root.synth, root.evaluation or root.report that the file imports."""
    return sorted(n for n in provenance.imported_modules(path, root)
                  if n.count(".") >= 1 and n.split(".")[1] in FORBIDDEN)


def test_the_scan_sees_imports_in_functions_relative_and_aliased(tmp_path):
    root = tmp_path / "webcam3d"
    (root / "synth").mkdir(parents=True)
    (root / "recon").mkdir()
    for f in ("__init__.py", "synth/__init__.py", "synth/presets.py", "report.py", "recon/__init__.py"):
        (root / f).write_text("")
    (root / "recon/a.py").write_text("def f():\n    from ..synth import presets\n")
    (root / "recon/b.py").write_text("import webcam3d.report as r\n")
    (root / "recon/c.py").write_text("from webcam3d import recon\nfrom . import a\n")
    assert forbidden_imports(root / "recon/a.py", root) == ["webcam3d.synth", "webcam3d.synth.presets"]
    assert forbidden_imports(root / "recon/b.py", root) == ["webcam3d.report"]
    assert forbidden_imports(root / "recon/c.py", root) == []


@pytest.mark.parametrize("path", stage_modules(), ids=lambda p: p.relative_to(SRC).as_posix())
def test_stage_module_imports_no_generator_evaluation_or_report(path):
    bad = forbidden_imports(path)
    assert bad == [], f"{path.relative_to(SRC)} imports {bad}"


def test_config_reaches_no_generator():
    reached = [f.relative_to(SRC).as_posix() for f in provenance.reached_files(SRC / "config.py")]
    assert not any(f.startswith("synth/") for f in reached), reached
