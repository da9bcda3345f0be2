"""Generate all nine synthetic twins and print a table of what was made and how long it took.

    PYTHONPATH=src nice -n 10 python benchmarks/synth.py OUT_DIR [--jobs 2] [--seed 0]
        [--duration SECONDS] [--only croatia,newyork]

Twins are generated `--jobs` at a time (default 2, as `snakemake --cores 2` would); the
table's seconds are each twin's own wall time, `total` the wall time of the whole run.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path


def _one(args: tuple[str, str, int, float | None]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from webcam3d.synth import generate_twin

    name, out, seed, duration = args
    t = time.perf_counter()
    m = generate_twin(name, Path(out) / name, seed=seed, duration=duration, progress=False)
    m["wall"] = time.perf_counter() - t
    return m


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--only", default="")
    a = ap.parse_args()
    from webcam3d.synth import TWINS

    names = [n for n in TWINS if not a.only or n in a.only.split(",")]
    t0 = time.perf_counter()
    head = f"{'twin':9} {'cameras':9} {'resolution':21} {'fps':11} {'duration':>8} {'objects':>7} {'in both':>7} {'seconds':>8} {'cpu s':>7}"
    print(head)
    print("-" * len(head), flush=True)
    results = []
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        futures = [ex.submit(_one, (n, str(a.out), a.seed, a.duration)) for n in names]
        for fut in as_completed(futures):  # one row per twin as soon as it is done
            m = fut.result()
            results.append(m)
            cams = m["cameras"]
            res = " / ".join(f"{c['width']}x{c['height']}" for c in cams.values())
            fps = " / ".join(f"{c['fps']:g}" for c in cams.values())
            print(f"{m['twin']:9} {len(cams):<9} {res:21} {fps:11} {m['duration']:8.0f} {m['objects']:7d} {m['objects_in_both']:7d} {m['wall']:8.1f} {m['timings']['cpu_total']:7.1f}", flush=True)
    total = time.perf_counter() - t0
    cpu = sum(m["timings"]["cpu_total"] for m in results)
    print(f"total wall time: {total:.1f} s for {len(results)} twins with {a.jobs} parallel jobs; CPU time {cpu:.1f} s "
          f"(CPU count {os.cpu_count()}, load average at the end {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
