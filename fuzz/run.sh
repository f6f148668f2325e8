#!/usr/bin/env bash
# Runs every fuzz target for SECONDS (default 180) from the committed seeds, one after the
# other, and prints libFuzzer's final execution count per target. Needs a nightly toolchain
# and cargo-fuzz. Usage: fuzz/run.sh [SECONDS] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")"
secs=${1:-180}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(obj off ply stl xyz pcd cla pipeline)
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t"
  cp -n "seeds/$t"/* "corpus/$t/" 2>/dev/null || true
  log="artifacts/$t.log"
  mkdir -p artifacts
  # -rss_limit_mb bounds memory: a header count that makes a parser allocate shows as a crash.
  if cargo +nightly fuzz run "$t" "corpus/$t" -- -max_total_time="$secs" -rss_limit_mb=1024 \
       -malloc_limit_mb=512 -print_final_stats=1 >"$log" 2>&1; then
    status=ok
  else
    status="CRASH (see $log and artifacts/$t/)"
  fi
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
  echo "$t: $execs executions in ${secs}s, corpus $(ls "corpus/$t" | wc -l) inputs: $status"
done
