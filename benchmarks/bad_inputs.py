"""Bad inputs and faults through the real commands; writes docs/bad_inputs.md: what the user
sees (exit status and the message), and whether any input file was changed.

    PYTHONPATH=src .venv/bin/python benchmarks/bad_inputs.py --table   # the checked table, ~1 min
    PYTHONPATH=src .venv/bin/python benchmarks/bad_inputs.py           # the end-to-end runs, ~20 min

--table runs every row of tests/unit/test_bad_inputs.py (the inputs checked before the first
job and the CLI's refusals; that test asserts each row and that the page lists them) and
rewrites that section of the page; without it, the cases that need whole workflow runs (no
overlap, no motion, a read-only folder, kill -9) rewrite theirs. Each case runs in its own
temporary directory; inputs are hashed before and after.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable


def env() -> dict:
    e = {k: v for k, v in os.environ.items() if k != "SNAKEMAKE_OUTPUT_CACHE"}
    e["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO / "src"), os.environ.get("PYTHONPATH")]))
    e["OMP_NUM_THREADS"] = "1"
    return e


def smk(wd: Path, *args: str) -> list[str]:
    return [PY, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(wd),
            "--workflow-profile", str(REPO / "workflow/profiles/default"), "--cores", "1", *args]


def cli(*args: str) -> list[str]:
    return [PY, "-m", "webcam3d.app.cli", *args]


def video(path: Path, n: int = 30, motion: bool = True, seed: int = 0, size=(160, 120)) -> Path:
    rng = np.random.default_rng(seed)
    bg = rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, size)
    for j in range(n):
        img = bg.copy()
        if motion:
            cv2.rectangle(img, (10 + 3 * j, 50), (20 + 3 * j, 60), (0, 0, 255), -1)
        wr.write(img)
    wr.release()
    return path


def config(wd: Path, body: str) -> Path:
    p = wd / "my.yaml"
    p.write_text(body)
    return p


def two_cams(wd: Path, a: Path, b: Path, ds: str = "bad") -> Path:
    return config(wd, f"datasets:\n  {ds}:\n    cameras:\n      cam0: {{video: {a}}}\n      cam1: {{video: {b}}}\n")


def digest(paths: list[Path]) -> dict[str, str]:
    out = {}
    for p in paths:
        for f in ([p] if p.is_file() else sorted(p.rglob("*")) if p.is_dir() else []):
            if f.is_file():
                out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def message(log: str) -> str:
    """The line a user reads: a webcam3d/InputError/configuration line, else the last line."""
    lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
    pats = [r"^webcam3d: ", r"InputError", r"Error in rule", r"Error:", r"error", r"failed", r"status"]
    for pat in pats:
        hit = [ln for ln in lines if re.search(pat, ln, re.I) and "Traceback" not in ln]
        if hit:
            if pat == r"InputError":
                return hit[-1]
            return hit[0]
    return lines[-1] if lines else "(no output)"


def case_results(wd: Path, ds: str = "bad") -> str:
    """What the workflow wrote for a dataset that ran: the report's stage statuses."""
    rep = wd / f"results/{ds}/report.html"
    if not rep.is_file():
        return ""
    sys.path.insert(0, str(REPO / "src"))
    from webcam3d.report.collect import collect
    from webcam3d.report.summary_page import stage_status

    st = stage_status(collect(wd / f"results/{ds}"))
    return "report written; stages: " + ", ".join(f"{k} {v}" for k, v in st.items())


# ------------------------------------------------------------------ the cases
def cases(tmp: Path):
    """The cases that need whole workflow runs (the others are rows of the checked table)."""
    good = video(tmp / "good0.mp4")
    good1 = video(tmp / "good1.mp4", seed=1)

    def c(name, setup):
        return name, setup

    def no_overlap(wd):
        a = video(wd / "sceneA.mp4", seed=10)
        b = video(wd / "sceneB.mp4", seed=20, size=(200, 100))
        cfg = two_cams(wd, a, b)
        return smk(wd, "--configfile", str(cfg), "--", "results/bad/report.html"), [cfg, a, b]

    def no_motion(wd):
        a = video(wd / "still0.mp4", motion=False)  # both cameras see the same static scene
        b = video(wd / "still1.mp4", motion=False)
        cfg = two_cams(wd, a, b)
        return smk(wd, "--configfile", str(cfg), "--", "results/bad/report.html"), [cfg, a, b]

    def readonly(wd):
        out = wd / "ro"
        out.mkdir()
        cfg = two_cams(wd, good, good1)
        # root ignores permission bits, so make it read-only for real with a read-only bind mount
        # where allowed; otherwise chmod (effective for ordinary users)
        os.chmod(out, 0o555)
        ro = subprocess.run(["mount", "--bind", "-o", "ro", str(out), str(out)], capture_output=True)
        return smk(out, "--configfile", str(cfg), "--", "results/bad/report.html"), [cfg], ro.returncode == 0

    def third_no_overlap(wd):
        a = video(wd / "same0.mp4", seed=3)
        b = video(wd / "same1.mp4", seed=3)  # the same scene as cam0
        other = video(wd / "elsewhere.mp4", seed=30, size=(200, 100))
        cfg = config(wd, f"datasets:\n  bad:\n    cameras:\n      cam0: {{video: {a}}}\n"
                         f"      cam1: {{video: {b}}}\n      cam2: {{video: {other}}}\n")
        return smk(wd, "--configfile", str(cfg), "--", "results/bad/report.html"), [cfg, a, b, other]

    def unreachable(wd):
        return cli("record", "http://127.0.0.1:9/stream.mjpg", "--duration", "2", "--timeout", "1", "--out", str(wd / "rec")), []

    return [
        c("two cameras with no overlap (different scenes)", no_overlap),
        c("videos with no motion (same static scene)", no_motion),
        c("a third camera that overlaps neither of the others", third_no_overlap),
        c("read-only output directory", readonly),
        c("record: nothing listens at the URL", unreachable),
    ]


def kill9_resume(tmp: Path) -> tuple[str, str, str]:
    """kill -9 of the whole Snakemake process group mid-job, then --rerun-incomplete."""
    wd = tmp / "kill9"
    wd.mkdir()
    a = video(wd / "long0.mp4", n=600, size=(640, 480))
    b = video(wd / "long1.mp4", n=600, size=(640, 480), seed=1)
    cfg = two_cams(wd, a, b, ds="k9")
    ref = tmp / "kill9ref"
    ref.mkdir()
    subprocess.run(smk(ref, "--configfile", str(cfg), "--", "results/k9/dataset.json"), env=env(), capture_output=True)
    before = digest([a, b, cfg])
    p = subprocess.Popen(smk(wd, "--configfile", str(cfg), "--", "results/k9/dataset.json"), env=env(),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    t0 = time.time()
    seen = ""
    while time.time() - t0 < 120:
        line = p.stdout.readline()
        seen += line
        if "rule frames" in line:
            time.sleep(0.8)
            break
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    killed_after = time.time() - t0
    again = smk(wd, "--configfile", str(cfg), "--", "results/k9/dataset.json")
    r = subprocess.run(again, env=env(), capture_output=True, text=True)
    log = r.stdout + r.stderr
    steps = [f"killed {killed_after:.1f} s in (during rule frames); plain rerun: exit {r.returncode}"
             + (f" \"{message(log)}\"" if r.returncode else "")]
    if r.returncode and "locked" in log:
        subprocess.run(smk(wd, "--configfile", str(cfg), "--unlock"), env=env(), capture_output=True)
        r = subprocess.run(again, env=env(), capture_output=True, text=True)
        log = r.stdout + r.stderr
        steps.append(f"after `--unlock` the rerun exits {r.returncode}")
    if "incomplete" in log.lower():
        steps.append("it redid the incomplete job (rerun-incomplete in the profile)")
    same, diff, timing = [], [], []
    for f in sorted((ref / "results").rglob("*")):
        if f.is_file():
            g = wd / f.relative_to(ref)
            if g.is_file() and g.read_bytes() == f.read_bytes():
                same.append(str(f.relative_to(ref)))
            elif g.suffix == ".json" and g.is_file() and _json_no_timing(g) == _json_no_timing(f):
                timing.append(str(f.relative_to(ref)))
            else:
                diff.append(str(f.relative_to(ref)))
    steps.append(f"{len(same)} outputs byte-identical to an uninterrupted run"
                 + (f", {len(timing)} identical except their run-time field `seconds`" if timing else "")
                 + (f", differing: {', '.join(diff)}" if diff else ""))
    unchanged = digest([a, b, cfg]) == before
    what = "; ".join(steps)
    return "kill -9 mid-job, then rerun", what, "unchanged" if unchanged else "CHANGED"


def _json_no_timing(p: Path) -> dict:
    import json

    d = json.loads(p.read_text())
    d.pop("seconds", None)
    return d


RUNS_BEGIN, RUNS_END = "<!-- runs of benchmarks/bad_inputs.py -->", "<!-- end of runs -->"


def replace_section(text: str, begin: str, end: str, body: str) -> str:
    """`text` with what lies between the markers `begin` and `end` replaced by `body`."""
    head, rest = text.split(begin, 1)
    return f"{head}{begin}\n{body}\n{end}{rest.split(end, 1)[1]}"


def run(out: Path) -> None:
    """The end-to-end cases and kill -9: their section of the page."""
    tmp = Path(tempfile.mkdtemp(prefix="webcam3d-bad-"))
    rows = []
    for name, setup in cases(tmp):
        wd = tmp / re.sub(r"\W+", "_", name)[:40]
        wd.mkdir()
        res = setup(wd)
        cmd, inputs = res[0], res[1]
        note = ""
        if len(res) > 2:
            note = " (read-only bind mount)" if res[2] else " (chmod 555; the run is as root, which ignores it)"
        before = digest(inputs)
        t = time.time()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env(), timeout=1800)
        seen = message(p.stdout + p.stderr)
        extra = case_results(wd if "read-only" not in name else wd / "ro")
        if p.returncode == 0 and extra:
            seen, extra = extra, ""
        unchanged = digest(inputs) == before
        rows.append((name + note, p.returncode, seen + (f" — {extra}" if extra else ""),
                     "unchanged" if unchanged else "CHANGED", f"{time.time() - t:.1f}"))
        subprocess.run(["umount", str(wd / "ro")], capture_output=True) if (wd / "ro").exists() else None
        print(f"{name}: rc={p.returncode} {seen[:150]}", file=sys.stderr)
    k = kill9_resume(tmp)
    lines = ["| case | exit | message | inputs | s |", "|---|---|---|---|---|"]
    for name, rc, seen, unch, dt in rows:
        seen = seen.replace(str(tmp), "<tmp>").replace("|", "\\|")
        lines.append(f"| {name} | {rc} | {seen} | {unch} | {dt} |")
    lines.append(f"| {k[0]} | – | {k[1]} | {k[2]} | – |")
    lines += ["", f"Run on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; commands: `snakemake ... --configfile my.yaml`"
              " (target `results/bad/report.html`) and `webcam3d record ...`."]
    out.write_text(replace_section(out.read_text(), RUNS_BEGIN, RUNS_END, "\n".join(lines)))
    shutil.rmtree(tmp, ignore_errors=True)
    print(out)


def run_table(out: Path) -> None:
    """Every row of tests/unit/test_bad_inputs.py: its section of the page."""
    sys.path.insert(0, str(REPO))
    from tests.unit.test_bad_inputs import CASES, DOC_BEGIN, DOC_END, doc_table, run_case, shown

    tmp = Path(tempfile.mkdtemp(prefix="webcam3d-bad-"))
    results = {}
    for i, case in enumerate(CASES):
        wd = tmp / str(i)
        wd.mkdir()
        rc, msg = run_case(case, wd)
        results[case.name] = (rc, shown(msg, wd))
        print(f"{case.name}: rc={rc} {results[case.name][1][:150]}", file=sys.stderr)
    out.write_text(replace_section(out.read_text(), DOC_BEGIN, DOC_END, doc_table(results)))
    shutil.rmtree(tmp, ignore_errors=True)
    print(out)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "bad_inputs.md")
    ap.add_argument("--table", action="store_true", help="run the rows of tests/unit/test_bad_inputs.py instead")
    args = ap.parse_args()
    (run_table if args.table else run)(args.out)
