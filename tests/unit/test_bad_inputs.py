"""Bad inputs and faults, as one table. Each row builds its inputs in a temporary folder, runs
what a user runs and asserts the message (a substring), the exit status, that no traceback is
shown and that no input file changed (sha256 before and after).

Rows marked `config` call what rules/common.smk runs before the first job
(webcam3d.config.prepare on config/config.yaml, config/datasets.yaml and the user's my.yaml,
merged as Snakemake merges them; the workflow exits with status 1 and these lines); rows
marked `snakemake` run `snakemake -n --configfile my.yaml`, rows marked `cli` the webcam3d
command. docs/bad_inputs.md lists the same rows with the message each gives
(test_docs_list_the_table; `benchmarks/bad_inputs.py --table` rewrites that list).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from tests.conftest import write_moving_square_video
from webcam3d import config as w3c
from webcam3d import synth

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "bad_inputs.md"
DOC_BEGIN = "<!-- rows of tests/unit/test_bad_inputs.py -->"
DOC_END = "<!-- end of rows -->"
DEFAULT_FILES = [REPO / "config/config.yaml", REPO / "config/datasets.yaml"]


@dataclass(frozen=True)
class Case:
    name: str  # what the user did
    build: Callable[[Path], str | list[str]]  # writes the inputs into a folder: my.yaml's text, or CLI arguments
    expect: str  # part of the message
    exit: int = 1
    how: str = "config"  # config | snakemake | cli


# ---------------------------------------------------------------- inputs
def video(wd: Path, name: str = "good0.mp4", n: int = 40, seed: int = 0) -> Path:
    return write_moving_square_video(wd / name, n_frames=n, seed=seed, shift=5 * seed)


def dataset(wd: Path, cam0: str | None = None, cam1: str | None = None, extra: str = "", ds: str = "bad") -> str:
    """my.yaml of a two-camera dataset: good videos unless a camera's entry is given."""
    cam0 = cam0 or f"{{video: {video(wd)}}}"
    cam1 = cam1 or f"{{video: {video(wd, 'good1.mp4', seed=1)}}}"
    return f"datasets:\n  {ds}:\n    cameras:\n      cam0: {cam0}\n      cam1: {cam1}\n{extra}"


def with_camera(entry: str) -> Callable[[Path], str]:
    """cam0 given by `entry` (formatted with the folder as {wd})."""
    return lambda wd: dataset(wd, cam0=entry.format(wd=wd))


def with_bytes(name: str, data: bytes, key: str = "video") -> Callable[[Path], str]:
    def build(wd: Path) -> str:
        (wd / name).write_bytes(data)
        return dataset(wd, cam0=f"{{{key}: {wd / name}}}")

    return build


def with_tracks(body: str | bytes, name: str = "cam1.txt", size: tuple[int, int] = (320, 240)) -> Callable[[Path], str]:
    """cam1 supplies the tracks file `body` for a 320 x 240 image at 10 fps."""

    def build(wd: Path) -> str:
        p = wd / name
        p.write_bytes(body.encode() if isinstance(body, str) else body)
        return dataset(wd, cam1=f"{{tracks: {p}, fps: 10, width: {size[0]}, height: {size[1]}}}")

    return build


def with_tracks_table(df: pd.DataFrame) -> Callable[[Path], str]:
    def build(wd: Path) -> str:
        df.to_parquet(wd / "cam1.parquet")
        return dataset(wd, cam1=f"{{tracks: {wd / 'cam1.parquet'}, fps: 10, width: 320, height: 240}}")

    return build


def track_lines(n: int = 30, frame0: int = 1) -> list[str]:
    return [f"{frame0 + i} {20 + 3 * i} {100 + i}" for i in range(n)]


def tracks_with(line: str, at: int = 5) -> str:
    """A good 3-column tracks file with `line` in place of its line `at` (after the header)."""
    lines = track_lines()
    lines[at - 2] = line
    return "frame x y\n" + "\n".join(lines) + "\n"


def with_control_points(body: str) -> Callable[[Path], str]:
    def build(wd: Path) -> str:
        (wd / "cp.csv").write_text(body)
        return dataset(wd, extra=f"    control_points: {wd / 'cp.csv'}\n")

    return build


GOOD_CP = "point_id,camera,x,y\n0,cam0,10,20\n0,cam1,12,21\n1,cam0,50,60\n1,cam1,52,61\n"


def gt_record(**change) -> dict:
    rec = {"width": 160, "height": 120, "model": "SIMPLE_DIVISION", "params": [150.0, 80.0, 60.0, 0.0],
           "cam_from_world": {"qw": 1.0, "qx": 0.0, "qy": 0.0, "qz": 0.0, "tx": 0.0, "ty": 0.0, "tz": 5.0},
           "fps": 10.0, "t0": 0.0}
    return rec | change


def with_ground_truth(cameras: str | dict | None, objects: pd.DataFrame | None = None, as_file: bool = False) -> Callable[[Path], str]:
    def build(wd: Path) -> str:
        gt = wd / "gt"
        if as_file:
            gt.write_text("not a folder\n")
        elif cameras is not None or objects is not None:
            gt.mkdir()
            if cameras is not None:
                (gt / "cameras.json").write_text(cameras if isinstance(cameras, str) else json.dumps(cameras))
            if objects is not None:
                objects.to_parquet(gt / "objects.parquet")
        return dataset(wd, extra=f"    ground_truth: {gt}\n")

    return build


def objects(**change) -> pd.DataFrame:
    df = pd.DataFrame({"object_id": [0, 0, 0], "kind": "car", "t": [0.0, 0.1, 0.2], "x": [1.0, 1.1, 1.2],
                       "y": [2.0, 2.0, 2.0], "z": [0.0, 0.0, 0.0]})
    for k, v in change.items():
        df[k] = v
    return df.drop(columns=[k for k, v in change.items() if v is None])


def config_only(body: str) -> Callable[[Path], str]:
    return lambda wd: body


def plus(extra: str) -> Callable[[Path], str]:
    """A good dataset and top-level settings `extra`."""
    return lambda wd: extra + dataset(wd)


def same_video_twice(spelling: Callable[[Path], str]) -> Callable[[Path], str]:
    def build(wd: Path) -> str:
        v = video(wd)
        return dataset(wd, cam0=f"{{video: {v}}}", cam1=f"{{video: {spelling(wd)}}}")

    return build


def notes(wd: Path) -> Path:
    """A folder holding only a note, no reconstruction."""
    (wd / "notrecon").mkdir()
    (wd / "notrecon/notes.txt").write_text("not a reconstruction\n")
    return wd / "notrecon"


def record(*args: str) -> Callable[[Path], list[str]]:
    return lambda wd: ["record", *(a.format(wd=wd) for a in args)]


# ---------------------------------------------------------------- the table
_GT_OK = {"cam0": gt_record(), "cam1": gt_record()}
_THREE_OBJECTS = "frame x y\n" + "\n".join(f"{f} {20 + 3 * f + 50 * o} {100 + 20 * o}" for f in range(60) for o in range(3)) + "\n"

CASES = [
    # configuration: keys, types and ranges
    Case("config typo (`vidoe:`)", with_camera("{{vidoe: x.mp4}}"), "unknown key datasets.bad.cameras.cam0.vidoe", how="snakemake"),
    Case("unknown top-level config key (`framez:`)", config_only("framez: {n_samples: 10}\n"), "unknown key framez"),
    Case("config value of the wrong type (`n_samples: many`)", config_only("frames: {n_samples: many}\n"),
         "frames.n_samples: 'many' is not of type 'integer'"),
    Case("fps: .inf", with_camera("{{video: {wd}/good0.mp4, fps: .inf}}"), "datasets.bad.cameras.cam0.fps: inf is not a finite number",
         how="snakemake"),
    Case("fps: .nan", with_camera("{{video: {wd}/good0.mp4, fps: .nan}}"), "datasets.bad.cameras.cam0.fps: nan is not a finite number"),
    Case("fps: 0", with_camera("{{video: {wd}/good0.mp4, fps: 0}}"), "datasets.bad.cameras.cam0.fps: 0 is less than or equal to the minimum of 0"),
    Case("fps: -25", with_camera("{{video: {wd}/good0.mp4, fps: -25}}"), "datasets.bad.cameras.cam0.fps: -25 is less than or equal to the minimum of 0"),
    Case("a negative tracker gate (`gate_px: -3`)", plus("tracking: {gate_px: -3}\n"), "tracking.gate_px: -3 is less than or equal to the minimum of 0"),
    Case("a tracker scale above 1", plus("tracking: {scale: 2}\n"), "tracking.scale: 2 is greater than the maximum of 1"),
    Case("detect_every: 0", plus("tracking: {detect_every: 0}\n"), "tracking.detect_every: 0 is less than the minimum of 1"),
    Case("an infinite sync search range", plus("sync: {search_range_s: .inf}\n"), "sync.search_range_s: inf is not a finite number"),
    Case("recording duration .nan", plus("recordings: {harbour: {url: 'http://127.0.0.1:9/x', duration: .nan}}\n"),
         "recordings.harbour.duration: nan is not a finite number"),
    Case("a negative seed", plus("seed: -1\n"), "seed: -1 is less than the minimum of 0"),
    Case("a distortion range upside down", plus("calibration: {two_view: {lam_min: 2.0, lam_max: 1.0}}\n"),
         "calibration.two_view.lam_min: 2.0 is above calibration.two_view.lam_max (1.0)"),
    Case("known focal .inf", with_camera("{{video: {wd}/good0.mp4, intrinsics: {{f: .inf}}}}"),
         "datasets.bad.cameras.cam0.intrinsics.f: inf is not a finite number"),
    Case("twin duration 0", config_only("datasets:\n  mini: {twin: branhot, duration: 0}\n"),
         "datasets.mini.duration: 0 is less than or equal to the minimum of 0"),
    Case("unknown scene preset", plus("tracking: {scene: boats}\n"), "tracking.scene: unknown preset 'boats'"),
    # configuration: names and cameras
    Case("dataset named `all_datasets`", lambda wd: dataset(wd, ds="all_datasets"),
         "datasets.all_datasets: reserved name (the workflow writes results/all_datasets itself)", how="snakemake"),
    Case("dataset named `twins`", lambda wd: dataset(wd, ds="twins"), "datasets.twins: reserved name"),
    Case("dataset name with odd characters (`my harbour!`)", lambda wd: dataset(wd, ds="'my harbour!'"),
         "datasets: 'my harbour!' does not match"),
    Case("camera name with odd characters (`cam_0`)", lambda wd: dataset(wd).replace("cam0:", "cam_0:"),
         "datasets.bad.cameras: 'cam_0' does not match"),
    Case("a single camera", lambda wd: "\n".join(dataset(wd).splitlines()[:-1]) + "\n", "datasets.bad.cameras: needs at least two cameras, got 1"),
    Case("both video and tracks for one camera", with_camera("{{video: {wd}/good0.mp4, tracks: {wd}/good0.mp4}}"),
         "datasets.bad.cameras.cam0: give exactly one of `video:` or `tracks:`"),
    Case("tracks without the image size", lambda wd: dataset(wd, cam1=f"{{tracks: {wd}/t.txt, fps: 10}}"),
         "datasets.bad.cameras.cam1.width: required when the camera supplies `tracks:`"),
    Case("the same video for two cameras", same_video_twice(lambda wd: f"{wd}/good0.mp4"),
         "datasets.bad.cameras.cam1.video: <tmp>/good0.mp4 is also the input of camera cam0", how="snakemake"),
    Case("the same video for two cameras, spelt differently", same_video_twice(lambda wd: f"{wd}/./sub/../good0.mp4"),
         "is also the input of camera cam0"),
    Case("reference camera not in the dataset", lambda wd: dataset(wd, extra="    reference: cam7\n"),
         "datasets.bad.reference: 'cam7' is not one of its cameras"),
    Case("a pair of unknown cameras", lambda wd: dataset(wd, extra="    pairs: [cam0__cam9]\n"),
         "datasets.bad.pairs: 'cam0__cam9' is not a pair of its cameras"),
    Case("unknown twin", config_only("datasets:\n  mini: {twin: atlantis}\n"), "datasets.mini.twin: 'atlantis' is not one of"),
    # configuration files as written
    Case("YAML syntax error in --configfile", lambda wd: dataset(wd).replace("cam1: {video:", "cam1: {video: [", 1),
         "Config file is not valid JSON or YAML", how="snakemake"),
    Case("a key given twice in my.yaml", lambda wd: dataset(wd) + "      cam1: {video: other.mp4}\n",
         "my.yaml line 6: key 'cam1' given twice (first on line 5)"),
    Case("my.yaml is a list, not settings", config_only("- a\n- b\n"), "Config file must be given as JSON or YAML with keys at top level",
         how="snakemake"),
    # videos
    Case("missing video file", with_camera("{{video: {wd}/nope.mp4}}"), "datasets.bad.cameras.cam0.video: <tmp>/nope.mp4: video file does not exist"),
    Case("a folder instead of a video", with_camera("{{video: {wd}}}"), "datasets.bad.cameras.cam0.video: <tmp>: is not a file"),
    Case("unreadable video (random bytes)", with_bytes("corrupt.mp4", np.random.default_rng(0).integers(0, 256, 20000, dtype=np.uint8).tobytes()),
         "cannot open video (unknown or corrupt format)"),
    Case("truncated video (first half of an mp4)", lambda wd: with_bytes(
        "truncated.mp4", video(wd, "full.mp4").read_bytes()[: (wd / "full.mp4").stat().st_size // 2])(wd), "cannot open video"),
    Case("zero-length video", with_bytes("empty.mp4", b""), "<tmp>/empty.mp4: cannot open video"),
    Case("too few frames (3)", lambda wd: dataset(wd, cam0=f"{{video: {video(wd, 'few.mp4', n=3)}}}"),
         "datasets.bad.cameras.cam0.video: <tmp>/few.mp4: only 3 frames, at least 10 needed (frames.min_frames)", how="snakemake"),
    # supplied tracks
    Case("tracks file missing", lambda wd: dataset(wd, cam1=f"{{tracks: {wd}/none.txt, fps: 10, width: 320, height: 240}}"),
         "datasets.bad.cameras.cam1.tracks: <tmp>/none.txt: tracks file does not exist"),
    Case("tracks: empty file", with_tracks(""), "<tmp>/cam1.txt: no data rows"),
    Case("tracks: only missing detections (0 0)", with_tracks("frame x y\n1 0 0\n2 0 0\n"), "no detections (every row is a missing detection"),
    Case("tracks: NaN in the frame column", with_tracks(tracks_with("nan 30 100")), "<tmp>/cam1.txt line 5: frame is nan (not a finite number)",
         how="snakemake"),
    Case("tracks: x = inf", with_tracks(tracks_with("4 inf 100")), "<tmp>/cam1.txt line 5: x is inf (not a finite number)"),
    Case("tracks: x = 5000 in a 320-px image", with_tracks(tracks_with("4 5000 100")), "line 5: x = 5000 is outside the image (0 to 320 px)"),
    Case("tracks: y below the image", with_tracks(tracks_with("4 30 -50")), "line 5: y = -50 is outside the image (0 to 240 px)"),
    Case("tracks: negative frame", with_tracks(tracks_with("-4 30 100")), "line 5: frame -4 is negative"),
    Case("tracks: frame 1e12", with_tracks(tracks_with("1e12 30 100")), "line 5: frame 1e+12 is implausibly large"),
    Case("tracks: frame 1.5", with_tracks(tracks_with("1.5 30 100")), "line 5: frame 1.5 is not a whole number"),
    Case("tracks: a garbage line in the middle", with_tracks(tracks_with("oops, not a detection")),
         "line 5: not numbers ('oops, not a detection')"),
    Case("tracks: a line with two values", with_tracks(tracks_with("4 30")), "line 5: 2 values, expected 3 (frame x y)"),
    Case("tracks: five columns", with_tracks("1 2 3 4 5\n"), "line 1: 5 values, expected 3 or 4 (frame x y [track_id])"),
    Case("tracks: a (frame, track_id) row twice", with_tracks("frame x y track_id\n1 10 10 0\n2 11 10 0\n2 12 10 0\n"),
         "line 4: frame 2 of track 0 repeats line 3"),
    Case("tracks: track_id 0.5", with_tracks("frame x y track_id\n1 10 10 0.5\n"), "line 2: track_id 0.5 is not a whole number"),
    Case("tracks: three objects in a 3-column file", with_tracks(_THREE_OBJECTS),
         "120 rows repeat the frame of an earlier row (frame 0 on line 2 and line 3): a file without a track_id column holds one object"),
    Case("tracks: not a text file", with_tracks(bytes(range(256)) * 4), "not a text file"),
    Case("tracks: Parquet without y", with_tracks_table(pd.DataFrame({"frame": [1, 2], "x": [1.0, 2.0]})), "needs columns frame, x, y"),
    Case("tracks: Parquet with x = NaN", with_tracks_table(pd.DataFrame({"frame": [1, 2], "x": [1.0, np.nan], "y": [5.0, 5.0]})),
         "cam1.parquet row 2: x is nan (not a finite number)"),
    Case("tracks: a corrupt Parquet file", with_tracks("PAR1 not really", name="cam1.parquet"), "cannot read Parquet table"),
    # control points
    Case("control points: file missing", lambda wd: dataset(wd, extra=f"    control_points: {wd}/cp.csv\n"),
         "datasets.bad.control_points: <tmp>/cp.csv: control points file does not exist"),
    Case("control points: no header", with_control_points("0,cam0,10,20\n"), "line 1: the header needs columns point_id, camera, x, y"),
    Case("control points: header only", with_control_points("point_id,camera,x,y\n"), "no control points"),
    Case("control points: unknown camera", with_control_points(GOOD_CP + "2,cam9,5,5\n"),
         "line 6: camera 'cam9' is not one of the dataset's cameras (cam0, cam1)"),
    Case("control points: x not a number", with_control_points(GOOD_CP + "2,cam0,abc,5\n"), "line 6: x 'abc' is not a number"),
    Case("control points: y = inf", with_control_points(GOOD_CP + "2,cam0,5,inf\n"), "line 6: y is inf (not a finite number)"),
    Case("control points: outside the image", with_control_points(GOOD_CP + "2,cam1,500,5\n"), "line 6: (500, 5) is outside camera cam1's 160 x 120 image"),
    Case("control points: a point twice in one camera", with_control_points(GOOD_CP + "1,cam1,53,62\n"), "line 6: point '1' of camera cam1 repeats line 5"),
    Case("control points: a missing field", with_control_points(GOOD_CP + "2,cam0,5\n"), "line 6: 3 fields, the header has 4"),
    Case("control points: empty point id", with_control_points(GOOD_CP + ",cam0,5,5\n"), "line 6: empty point_id"),
    # ground truth
    Case("ground truth: folder missing", with_ground_truth(None), "datasets.bad.ground_truth: <tmp>/gt: ground-truth folder does not exist"),
    Case("ground truth: a file, not a folder", with_ground_truth(None, as_file=True), "<tmp>/gt: is not a folder"),
    Case("ground truth: no cameras.json", with_ground_truth(None, objects()), "<tmp>/gt: has no cameras.json"),
    Case("ground truth: cameras.json not JSON", with_ground_truth("{cam0: oops"), "cameras.json: cannot read JSON"),
    Case("ground truth: camera record without params", with_ground_truth(_GT_OK | {"cam1": {k: v for k, v in gt_record().items() if k != "params"}}),
         "cameras.json camera cam1: missing params"),
    Case("ground truth: NaN focal", with_ground_truth(json.dumps(_GT_OK).replace("150.0", "NaN", 1)), "cameras.json camera cam0: f is nan (not a finite number)"),
    Case("ground truth: cameras of another dataset", with_ground_truth({"camA": gt_record(), "camB": gt_record()}),
         "names none of the dataset's cameras (cam0, cam1)"),
    Case("ground truth: objects without z", with_ground_truth(_GT_OK, objects(z=None)), "missing columns ['z']"),
    Case("ground truth: objects with t = inf", with_ground_truth(_GT_OK, objects(t=[0.0, np.inf, 0.2])), "objects.parquet row 2: t is inf (not a finite number)"),
    # the webcam3d command
    Case("record: unsupported URL scheme (ftp)", record("ftp://cam.example.com/live", "--duration", "2", "--out", "{wd}/rec"),
         "unsupported URL scheme 'ftp'", exit=2, how="cli"),
    Case("record: a plain path instead of a URL", lambda wd: record(str(video(wd)), "--duration", "2", "--out", "{wd}/rec")(wd),
         "unsupported URL scheme '(none)'", exit=2, how="cli"),
    Case("export: folder without a reconstruction", lambda wd: ["export", str(notes(wd)), str(wd / "out")],
         "no sparse/, cameras.parquet or trajectories.parquet to export", exit=2, how="cli"),
]


# ---------------------------------------------------------------- running a row
def digest(wd: Path) -> dict[str, str]:
    return {str(f): hashlib.sha256(f.read_bytes()).hexdigest() for f in sorted(wd.rglob("*")) if f.is_file()}


def load_merged(files: list[Path]) -> dict:
    """The config Snakemake builds from these files (later files update earlier ones)."""
    from snakemake.utils import update_config

    merged: dict = {}
    for f in files:
        update_config(merged, yaml.safe_load(f.read_text()) or {})
    return merged


def env() -> dict:
    e = {k: v for k, v in os.environ.items() if k != "SNAKEMAKE_OUTPUT_CACHE"}
    e["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO / "src"), os.environ.get("PYTHONPATH")]))
    return e


def run_case(case: Case, wd: Path, inputs: dict[str, str] | None = None) -> tuple[int, str]:
    """(exit status, what the user reads) of one row, its inputs built in folder wd; `inputs`
    receives the sha256 of every input file, taken before the run."""
    built = case.build(wd)
    if case.how != "cli":
        (wd / "my.yaml").write_text(built)
    if inputs is not None:
        inputs.update(digest(wd))
    if case.how == "cli":
        p = subprocess.run([sys.executable, "-m", "webcam3d.app.cli", *built], capture_output=True, text=True,
                           env=env(), timeout=120, cwd=wd)
        return p.returncode, (p.stdout + p.stderr).strip()
    cfg = wd / "my.yaml"
    if case.how == "snakemake":
        p = subprocess.run([sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(wd),
                            "-n", "--configfile", str(cfg)], capture_output=True, text=True, env=env(), timeout=300)
        return p.returncode, (p.stdout + p.stderr).strip()
    files = [*DEFAULT_FILES, cfg]
    schema = w3c.load_schema(REPO / "workflow/schemas/config.schema.yaml")
    try:
        w3c.prepare(load_merged(files), schema, twins={t: synth.twin_cameras(t) for t in synth.TWINS},
                    stages=("tracking",), files=files)
    except w3c.ConfigError as exc:
        return 1, w3c.exit_message(exc)
    return 0, ""


def shown(message: str, wd: Path) -> str:
    """The message as docs/bad_inputs.md shows it: the folder as <tmp>, lines joined."""
    return " / ".join(ln.strip() for ln in message.replace(str(wd), "<tmp>").splitlines() if ln.strip())


SEEN: dict[str, tuple[int, str]] = {}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input(case, tmp_path):
    from webcam3d.supplied import MAX_LINES

    wd = tmp_path / "case"
    wd.mkdir()
    inputs: dict[str, str] = {}
    rc, message = run_case(case, wd, inputs)
    text = shown(message, wd)
    SEEN[case.name] = (rc, text)
    assert rc == case.exit, message
    assert case.expect in text, message
    assert "Traceback" not in message, message
    after = digest(wd)
    assert (inputs or case.how == "cli") and all(after.get(f) == h for f, h in inputs.items()), "an input file changed"
    lines = [ln for ln in message.splitlines() if ln.strip()]
    assert len(lines) <= MAX_LINES + 1, lines  # one line per problem, one more counting the rest
    if case.how == "config" or (case.how == "snakemake" and "webcam3d" in message):
        assert all(ln.startswith("webcam3d: configuration error: ") for ln in lines), lines


def test_table_is_large_and_names_are_unique():
    assert len(CASES) >= 40 and len({c.name for c in CASES}) == len(CASES)


# ---------------------------------------------------------------- docs/bad_inputs.md
def doc_rows(text: str) -> list[list[str]]:
    """The cells of the table rows between DOC_BEGIN and DOC_END."""
    body = text.split(DOC_BEGIN, 1)[1].split(DOC_END, 1)[0]
    rows = [ln for ln in body.splitlines() if ln.startswith("| ")][1:]  # after the head
    return [[c.strip().replace("\\|", "|") for c in ln.strip("| ").split(" | ")] for ln in rows]


def doc_table(results: dict[str, tuple[int, str]]) -> str:
    """The rows of docs/bad_inputs.md from the results {case name: (exit, message)}."""
    lines = ["| case | checked by | exit | message |", "|---|---|---|---|"]
    for c in CASES:
        rc, text = results[c.name]
        lines.append(f"| {c.name} | {c.how} | {rc} | {text.replace('|', chr(92) + '|')} |")
    return "\n".join(lines)


def test_docs_list_the_table():
    rows = doc_rows(DOC.read_text())
    assert [r[0] for r in rows] == [c.name for c in CASES], "docs/bad_inputs.md: run benchmarks/bad_inputs.py --table"
    for c, (name, how, rc, text) in zip(CASES, rows):
        assert (how, int(rc)) == (c.how, c.exit) and c.expect in text, name
        if name in SEEN:  # the row ran in this session: the docs show its message
            assert SEEN[name] == (int(rc), text), name


# ---------------------------------------------------------------- inputs that are accepted
def test_good_inputs_pass(tmp_path):
    """Text control-point ids, a named-column tracks file and a ground-truth folder together."""
    cases = [with_control_points("point_id,camera,x,y\ncp00,cam0,10,20\ncp00,cam1,12,21\ntower,cam0,50,60\n"),
             with_tracks("track_id,frame,x,y\n" + "".join(f"{o},{f},{20 + f + 50 * o},{100}\n" for f in range(30) for o in range(2))),
             with_ground_truth(_GT_OK, objects())]
    for k, build in enumerate(cases):
        wd = tmp_path / str(k)
        wd.mkdir()
        assert run_case(Case("good", build, ""), wd) == (0, "")


def test_reserved_names_cover_the_workflow_folders():
    """Every results/<name> the rules write that is not results/{ds} is a reserved dataset name."""
    import re

    owned = set()
    for f in [REPO / "Snakefile", *(REPO / "rules").glob("*.smk")]:
        owned |= set(re.findall(r"results/([A-Za-z0-9_-]+)", f.read_text()))
    defaults = load_merged(DEFAULT_FILES)
    assert owned - w3c.reserved_dataset_names(defaults["twins_dir"]) == set()
    assert "twins" in w3c.reserved_dataset_names(defaults["twins_dir"])


def test_text_control_point_ids_give_the_same_errors():
    """e_cp and the static 3D error with ids `cp00`, ... equal those with the integers 0, ..."""
    sys.path.insert(0, str(REPO / "tests/unit/recon"))
    from synthetic import scene

    from webcam3d.evaluation.reconstruction import _static_errors
    from webcam3d.recon.metrics import e_cp
    from webcam3d.recon.problem import State

    gt, prob = scene(seed=0, duration=5.0)
    state = State(poses={i: c.pose for i, c in enumerate(gt["cameras"])},
                  intr={i: np.array(c.intrinsics.params, float) for i, c in enumerate(gt["cameras"])})
    rows = []
    for c in gt["cameras"]:
        uv, _ = c.project(gt["points"][:12])
        rows += [(k, c.name, *(uv[k] + 0.3)) for k in range(12) if c.in_image(uv[k : k + 1])[0]]
    cp = pd.DataFrame(rows, columns=["point_id", "camera", "x", "y"])
    named = cp.assign(point_id=[f"cp{k:02d}" for k in cp.point_id])
    pts_int, pts_txt = {}, {}
    assert e_cp(prob, state, cp, pts_int) == e_cp(prob, state, named, pts_txt)
    gt_points = pd.DataFrame({"point_id": np.arange(12), **dict(zip("xyz", gt["points"][:12].T))})
    align = (1.0, np.eye(3), np.zeros(3))
    expected = _static_errors(gt_points, pts_int, align)
    assert expected["n"] > 0
    assert _static_errors(gt_points.assign(point_id=[f"cp{k:02d}" for k in range(12)]), pts_txt, align) == expected
