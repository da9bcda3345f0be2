"""A rule's `code` param is the hash of the webcam3d modules its script reaches through imports
(webcam3d.provenance.code_for, rules/common.smk script_code). Editing a library module that
only one stage reaches, and only indirectly, reruns exactly that stage's jobs and what depends
on them: shown with dry runs on tiny data, in a copy of the repository whose rule scripts keep
their imports (so their code hashes) but only create empty outputs, so no stage computes."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from smk import REPO, copy_repo, jobs_run, snakemake  # noqa: E402

from webcam3d import provenance  # noqa: E402

TARGETS = ["results/tiny/calibration.csv", "results/tiny/sync.json", "results/tiny/dataset.json"]
_RULE = re.compile(r"(?m)^rule (\w+):\n")


def rule_blocks(repo: Path) -> dict[str, tuple[str, str]]:
    """{rule name: (its rules/*.smk file name, its text)} of the named rules."""
    out = {}
    for smk in sorted((repo / "rules").glob("*.smk")):
        text = smk.read_text()
        starts = list(_RULE.finditer(text))
        for i, m in enumerate(starts):
            end = starts[i + 1].start() if i + 1 < len(starts) else len(text)
            out[m.group(1)] = (smk.name, text[m.end():end])
    return out


def rule_script(block: str) -> str | None:
    m = re.search(r'script:\s*"\.\./workflow/scripts/(\w+\.py)"', block)
    return m and m.group(1)


def test_every_rule_hashes_its_own_script():
    """No hand-kept module lists: each rule's code param names the script the rule runs."""
    scripts = 0
    for rule, (smk, block) in rule_blocks(REPO).items():
        if smk == "record.smk" or not rule_script(block):
            continue
        scripts += 1
        assert re.findall(r"code=(\w+)\(([^)]*)\)", block) == [("script_code", f'"{rule_script(block)}"')], rule
    synth = (REPO / "rules/synth.smk").read_text()
    assert 'code=script_code("synth_twin.py")' in synth and "code_version" not in synth
    assert scripts >= 15


def _write_config(path: Path, videos) -> Path:
    path.write_text("datasets:\n  tiny:\n    cameras:\n"
                    + "".join(f"      cam{i}: {{video: {v}}}\n" for i, v in enumerate(videos)))
    return path


def reasons(dry_run: str) -> dict[str, set[str]]:
    """{reason: rules} of the Reasons section that ends a dry run."""
    text = dry_run.split("\nReasons:\n", 1)[-1]
    return {m.group(1): set(m.group(2).split(", "))
            for m in re.finditer(r"(?m)^    (\S[^\n]*):\n        (\S[^\n]*)$", text)}


def _stub_scripts(repo: Path) -> None:
    """Each rule script keeps its source, imports included, unexecuted, and writes empty outputs."""
    for script in (repo / "workflow/scripts").glob("*.py"):
        body = "".join(f"    {line}" if line.strip() else line for line in script.read_text().splitlines(True))
        script.write_text("if False:\n" + body + "\n\nfrom pathlib import Path\n\n"
                          "for f in snakemake.output:\n"
                          "    Path(f).parent.mkdir(parents=True, exist_ok=True)\n"
                          "    Path(f).touch()\n")


def _indirect_module_of_one_stage(repo: Path, in_dag: set[str]) -> tuple[Path, list[str]]:
    """A module of the copy's src/webcam3d that the scripts of exactly one rules file reach, none
    of them by importing it directly, and a rule of `in_dag` among them (the first such module
    by path); with the rules of `in_dag` that reach it."""
    root = repo / "src" / "webcam3d"
    stages: dict[Path, set[str]] = {}  # module -> rules files whose scripts reach it
    direct: set[Path] = set()
    for smk in (repo / "rules").glob("*.smk"):
        for name in re.findall(r'"\.\./workflow/scripts/(\w+\.py)"', smk.read_text()):
            script = repo / "workflow/scripts" / name
            for f in provenance.reached_files(script, root):
                stages.setdefault(f, set()).add(smk.name)
            direct |= {provenance.module_file(n, root) for n in provenance.imported_modules(script, root)}
    blocks = rule_blocks(repo)
    for module, smks in sorted(stages.items()):
        users = {r for r in in_dag if r in blocks and
                 module in provenance.reached_files(repo / "workflow/scripts" / rule_script(blocks[r][1]), root)}
        if len(smks) == 1 and module not in direct and module.name != "__init__.py" and users:
            return module, sorted(users)
    raise AssertionError("no module is reached by one stage only, and only indirectly")


@pytest.mark.slow
def test_editing_an_indirect_module_reruns_its_stage_and_downstream_only(tmp_path, tiny_videos):
    repo = copy_repo(tmp_path / "repo")
    scripts = {p.name: provenance.code_for(p) for p in (REPO / "workflow/scripts").glob("*.py")}
    _stub_scripts(repo)
    assert {p.name: provenance.code_for(p) for p in (repo / "workflow/scripts").glob("*.py")} == scripts
    wd = tmp_path / "wd"
    wd.mkdir()
    cfg = _write_config(tmp_path / "tiny.yaml", tiny_videos)
    base = ("--cores", "1", "--configfile", str(cfg))

    def dry(*extra: str) -> str:
        return snakemake(wd, "-n", *base, *extra, "--", *TARGETS, profile=None, repo=repo).log

    every = set(jobs_run(snakemake(wd, *base, "--", *TARGETS, profile=None, repo=repo).log))
    assert "Nothing to be done" in dry()

    module, users = _indirect_module_of_one_stage(repo, {r for r, _ in every})
    expected = set(jobs_run(dry("--forcerun", *users)))
    module.write_text(module.read_text() + "\n# an edit to the library\n")
    log = dry()
    rerun = set(jobs_run(log))
    assert rerun == expected, (module, users, sorted(rerun ^ expected))
    assert {r for r, _ in rerun} > set(users) and rerun < every, (module, sorted(rerun))
    why = reasons(log)  # a job whose inputs are rebuilt is listed under that reason only
    assert set() < why.pop("params have changed since last execution") <= set(users), log[-3000:]
    assert set(why) <= {"input files updated by another job"}, why
