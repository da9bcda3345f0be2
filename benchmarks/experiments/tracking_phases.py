"""Where one camera's tracking wall time goes: the serial steps before and after the
threaded per-frame loop, and each thread's CPU (the fixed cost on short clips).

    OMP_NUM_THREADS=1 PYTHONPATH=src .venv/bin/python benchmarks/experiments/tracking_phases.py croatia cam1 [--repeat 2]

Runs webcam3d.tracking.track_video on results/twins/<twin>/<cam>.mp4 with the workflow's
settings for that camera (as benchmarks/tracking.py resolves them), timing (perf_counter) the
steps that run in the main thread while the worker waits: the luma check, decoding the
warm-up head, the background warm-up and post-processing (with its parts). Prints them with
the tracking wall time (without the decode-only probe) and the threads' CPU seconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "src"))
sys.path.insert(0, str(REPO / "benchmarks"))

import tracking as bench  # noqa: E402  (benchmarks/tracking.py: the workflow's settings)

from webcam3d.tracking import postprocess as P  # noqa: E402
from webcam3d.tracking import video as T  # noqa: E402

SERIAL = [(T, "luma_mapping"), (T, "_head_frames"), (T, "_warm_grays"), (T.Detector, "warmup"), (T, "post_process")]
"""The main thread's steps before and after the per-frame loop (the worker idles)."""
PARTS = [(P, n) for n in ("link_tracklets", "group_tracks", "drop_duplicates", "filter_tracks", "bridge_gaps")]
"""Parts of post_process, timed within it."""


def _timed(owner, name: str, acc: dict) -> None:
    f = getattr(owner, name)

    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            acc[name] = acc.get(name, 0.0) + time.perf_counter() - t

    setattr(owner, name, wrapper)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("twin")
    ap.add_argument("camera")
    ap.add_argument("--twins-dir", type=Path, default=REPO / "results/twins")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    video = args.twins_dir / args.twin / f"{args.camera}.mp4"
    if not video.is_file():
        sys.exit(f"{video}: no such twin video (make it with `snakemake --cores 2 results/all_datasets`)")
    acc: dict[str, float] = {}
    for owner, name in SERIAL + PARTS:
        _timed(owner, name, acc)
    conf = bench.camera_conf(bench.load_config([]), args.twin, args.camera, {})
    for _ in range(args.repeat):
        acc.clear()
        _, info = T.track_video(video, conf, progress=False)
        main_cpu, *workers = info["thread_cpu_seconds"]
        serial = sum(acc.get(name, 0.0) for _, name in SERIAL)
        print(f"{args.twin}/{args.camera}: tracking wall {info['seconds']:.2f} s (fps_ratio {info['fps_ratio']:.3f}), "
              f"serial steps {serial:.2f} s ({serial / info['seconds']:.0%}); CPU main {main_cpu:.2f} s, "
              f"workers {', '.join(f'{w:.2f}' for w in workers) or '-'} s")
        print("   " + ", ".join(f"{k} {v:.3f}" for k, v in acc.items()))


if __name__ == "__main__":
    main()
