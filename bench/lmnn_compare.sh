#!/usr/bin/env bash
# csd's LMNN against the author's pylmnn on the same inputs (issue 4 benchmark).
#   bench/lmnn_compare.sh [PIPELINE] [CACHE] [OUT] [JOBS]
# Builds PIPELINE (computes the per-shape chain once), runs the Rust benchmark (one fit and
# the whole learning stage, fixed and with the 12-trial search), then pylmnn on the exported CSVs.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
pipeline="${1:-$here/pipelines/humans.toml}"
cache="${2:-/tmp/csd-bench-cache}"
out="${3:-/tmp/csd-bench-out}"
jobs="${4:-2}"
cd "$here"
cargo build --release
./target/release/csd build "$pipeline" --cache "$cache" --quiet --jobs "$jobs" >/dev/null
cargo bench --bench lmnn_bench -- "$pipeline" "$cache" "$out" "$jobs" >/dev/null
python3 -c "import pylmnn" 2>/dev/null || pip install pylmnn scikit-learn
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python3 bench/lmnn_pylmnn.py "$out"
