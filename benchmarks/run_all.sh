#!/usr/bin/env bash
# Whole-workflow performance suite: scratch / no-op / partial rebuild / decode floor.
# Usage: benchmarks/run_all.sh [--tiny] [--target T] [--configfile F] [--workdir D] [--cores N]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || PY=python3
exec nice -n 10 env OMP_NUM_THREADS=1 "$PY" benchmarks/run_all.py "$@"
