"""Compare two results trees of the workflow (e.g. before and after a refactor).

    python benchmarks/compare_results.py OLD/results NEW/results [--ignore-key KEY ...]

Every .parquet, .csv, .json, .txt and .bin (COLMAP models) present in both trees (the twins
excepted) is compared: tables with DataFrame.equals, JSON records value by value, .txt and .bin byte
for byte. Keys and columns that measure the run
rather than the result (times, throughput, threads, code hashes, versions) are left out, and
so are the keys named with --ignore-key (e.g. a key the new code adds). Prints the counts,
then one line per differing file with the key paths that differ; exits 1 if any differ.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path

import pandas as pd

RUN_KEYS = re.compile(r"seconds|wall|cpu|elapsed|runtime|_s$|threads|^code$|host|version|date|"
                      r"^fps$|fps_ratio|decode_fps|busiest_thread_ratio|load")
"""Keys that measure the run (times, tracking throughput `fps`, load), not the result."""


def json_diff(a, b, ignore: set[str], path: str = "") -> list[str]:
    """Key paths at which two JSON values differ (dict keys in RUN_KEYS or `ignore` skipped)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if RUN_KEYS.search(str(k)) or k in ignore:
                continue
            if k not in a or k not in b:
                out.append(f"{path}.{k} ({'only new' if k not in a else 'only old'})")
            else:
                out += json_diff(a[k], b[k], ignore, f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return sorted({d for x, y in zip(a, b) for d in json_diff(x, y, ignore, f"{path}[]")})
    return [] if json.dumps(a) == json.dumps(b) else [path or "(value)"]


def table_diff(a: pd.DataFrame, b: pd.DataFrame, ignore: set[str]) -> list[str]:
    """Columns at which two tables differ (shape and column set first)."""
    keep = lambda df: df[[c for c in df.columns if not RUN_KEYS.search(str(c)) and c not in ignore]]
    a, b = keep(a), keep(b)
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        return [f"columns {list(a.columns)} rows {len(a)} vs {list(b.columns)} rows {len(b)}"]
    return [c for c in a.columns if not a[c].equals(b[c])]


def read(p: Path):
    if p.suffix == ".json":
        return json.loads(p.read_text())
    if p.suffix in (".bin", ".txt"):
        return p.read_bytes()
    return pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)


def result_files(root: Path) -> set[Path]:
    """The result files below root, through the symlinks of cached outputs (twins left out)."""
    out = set()
    for d, _, names in os.walk(root, followlinks=True):
        rel = Path(d).relative_to(root)
        if rel.parts[:1] != ("twins",):
            out |= {rel / n for n in names if Path(n).suffix in (".parquet", ".csv", ".json", ".txt", ".bin")}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--ignore-key", action="append", default=[], help="a JSON key or column left out")
    args = ap.parse_args()
    ignore = set(args.ignore_key)
    fo, fn = result_files(args.old), result_files(args.new)
    same, differ = 0, []
    for rel in sorted(fo & fn):
        a, b = read(args.old / rel), read(args.new / rel)
        if rel.suffix in (".bin", ".txt"):
            d = [] if a == b else ["bytes"]
        else:
            d = json_diff(a, b, ignore) if rel.suffix == ".json" else table_diff(a, b, ignore)
        if d:
            differ.append(f"{rel}: {', '.join(d[:6])}" + (f" (+{len(d) - 6})" if len(d) > 6 else ""))
        else:
            same += 1
    print(f"{same} identical, {len(differ)} differing, {len(fo - fn)} only in old, {len(fn - fo)} only in new")
    for line in differ:
        print("DIFF", line)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
