"""Content-addressed caching and partial rebuilds through the default profile.

Change one camera's setting -> only that camera's job of the cached stage and what depends on
it run; change it back -> that job is restored from the cache (no job of the stage computes)
and the outputs are byte-identical to the first build.

Takes ~1.5 min alone, ~4.5 min on a loaded 2-core machine.

STAGE is the per-camera cached rule the demonstration runs on and CHANGE the per-camera
setting it flips: the tracking rule and the camera's tracker preset (mog2 -> knn). TARGET is
the camera's tracks and the dataset summary (from the cameras' facts, rule `camera`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from smk import cache_events, copy_repo, jobs_run, snakemake  # noqa: E402

STAGE = "tracking"
STAGE_OUTPUTS = ["tracks.parquet", "tracks.json", "tracks.png"]
CHANGE = {"tracking": "{preset: knn}"}
TARGET = ["results/tiny/dataset.json", "results/tiny/cams/cam0/tracks.parquet", "results/tiny/cams/cam1/tracks.parquet"]


def write_config(path: Path, videos, cam1_extra: dict) -> Path:
    extra = "".join(f", {k}: {v}" for k, v in cam1_extra.items())
    path.write_text(
        "datasets:\n  tiny:\n    cameras:\n"
        f"      cam0: {{video: {videos[0]}}}\n"
        f"      cam1: {{video: {videos[1]}{extra}}}\n"
    )
    return path


def snapshot(workdir: Path) -> dict[str, bytes]:
    return {p.relative_to(workdir).as_posix(): p.read_bytes()
            for p in sorted((workdir / "results").rglob("*")) if p.is_file()}


def test_partial_rebuild_and_restore_from_cache(tmp_path, tiny_videos):
    wd = tmp_path / "wd"
    wd.mkdir()
    cfg = write_config(tmp_path / "tiny.yaml", tiny_videos, {})
    args = ("--cores", "2", "--configfile", str(cfg), "--", *TARGET)

    first = snakemake(wd, *args)
    ran = jobs_run(first.log)
    assert sorted(w for r, w in ran if r == STAGE) == ["cam=cam0, ds=tiny", "cam=cam1, ds=tiny"], ran
    ev = cache_events(first.log)
    assert sum(f.split("/")[-1] in STAGE_OUTPUTS for f in ev["stored"]) == 2 * len(STAGE_OUTPUTS), \
        "both cameras' tracking outputs stored in the cache"
    assert (wd / ".cache/snakemake").is_dir() and any((wd / ".cache/snakemake").iterdir()), \
        "the default cache location is .cache/snakemake in the working directory"
    built = snapshot(wd)

    noop = snakemake(wd, *args)
    assert "Nothing to be done" in noop.log and jobs_run(noop.log) == []

    # one camera's setting changes: only that camera's job and what depends on it run
    write_config(cfg, tiny_videos, CHANGE)
    changed = snakemake(wd, *args)
    ran = jobs_run(changed.log)
    assert [w for r, w in ran if r == STAGE] == ["cam=cam1, ds=tiny"], ran
    assert not any("cam0" in w for _, w in ran), ran
    assert {r for r, _ in ran} <= {STAGE, "dataset_info"}, ran  # dataset_info: its params hold the dataset entry
    ev = cache_events(changed.log)
    assert ev["stored"] and all("cam1" in f for f in ev["stored"]) and not ev["fetched"]
    assert snapshot(wd) != built

    # changed back: restored from the cache, the stage computes nothing
    write_config(cfg, tiny_videos, {})
    back = snakemake(wd, *args)
    ev = cache_events(back.log)
    assert ev["stored"] == [], "nothing of the stage was recomputed and stored again"
    assert sorted(ev["fetched"]) == sorted(f"results/tiny/cams/cam1/{n}" for n in STAGE_OUTPUTS)
    assert [w for r, w in jobs_run(back.log) if r == STAGE] == ["cam=cam1, ds=tiny"]
    assert snapshot(wd) == built, "restored outputs are byte-identical to the first build"
    assert "Nothing to be done" in snakemake(wd, *args).log


def test_library_code_change_triggers_rerun(tmp_path, tiny_videos):
    """A rule's `code` param is the hash of the library modules its script reaches through
    imports (webcam3d.provenance.code_for): editing one reruns the rules that reach it
    (tests/workflow/test_code_hashes.py shows that nothing else reruns)."""
    repo = copy_repo(tmp_path / "repo")
    wd = tmp_path / "wd"
    wd.mkdir()
    cfg = write_config(tmp_path / "tiny.yaml", tiny_videos, {})
    args = ("--cores", "2", "--configfile", str(cfg), "--", "results/tiny/dataset.json")
    snakemake(wd, *args, repo=repo)
    lib = repo / "src/webcam3d/frames.py"
    lib.write_text(lib.read_text() + "\n# an edit to the library\n")
    again = snakemake(wd, *args, repo=repo)
    ran = jobs_run(again.log)
    assert sorted(w for r, w in ran if r == "camera") == ["cam=cam0, ds=tiny", "cam=cam1, ds=tiny"], ran
    assert "Params have changed" in again.log and "code" in again.log


@pytest.mark.parametrize("value", ["relative/cache"])
def test_relative_cache_location_is_made_absolute(tmp_path, tiny_videos, value):
    wd = tmp_path / "wd"
    wd.mkdir()
    cfg = write_config(tmp_path / "tiny.yaml", tiny_videos, {})
    snakemake(wd, "--cores", "1", "--configfile", str(cfg), "--", "results/tiny/cams/cam0/background.png",
              extra_env={"SNAKEMAKE_OUTPUT_CACHE": value})
    link = wd / "results/tiny/cams/cam0/background.png"
    assert link.is_symlink() and Path(link.readlink()).is_absolute()
    assert (wd / value).is_dir() and link.resolve().parent == (wd / value).resolve()


def test_twin_is_restored_from_the_cache_in_another_working_directory(tmp_path):
    """Twin generation is cached: a second project that asks for the same twin (same spec,
    seed, duration and generator code) gets it from the shared cache without generating it."""
    cfg = tmp_path / "mini.yaml"
    cfg.write_text("datasets:\n  mini: {twin: branhot, duration: 3.0}\n")
    shared = {"SNAKEMAKE_OUTPUT_CACHE": str(tmp_path / "cache")}
    target = ("--cores", "1", "--configfile", str(cfg), "--", "results/twins/mini/manifest.json")
    logs = []
    for name in ("first", "second"):
        wd = tmp_path / name
        wd.mkdir()
        logs.append(snakemake(wd, *target, extra_env=shared).log)
    assert "synth_mini" in logs[0] and "results/twins/mini/cam0.mp4" in cache_events(logs[0])["stored"]
    ev = cache_events(logs[1])
    assert ev["stored"] == [] and "results/twins/mini/cam1.mp4" in ev["fetched"], logs[1][-2000:]
    a, b = (tmp_path / n / "results/twins/mini/manifest.json" for n in ("first", "second"))
    assert a.read_bytes() == b.read_bytes()
