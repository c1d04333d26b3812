#!/usr/bin/env bash
# Builds the libFuzzer targets (Clang 14, ASan+UBSan) and runs each for a bounded
# time (SAWCAL_FUZZ_SECONDS, default 60) from its committed corpus. Any crash,
# leak, sanitizer finding or timeout fails. New inputs go to a scratch corpus in
# the build folder, never into fuzz/corpus/. Writes build/fuzz/fuzz-summary.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${SAWCAL_FUZZ_SECONDS:-60}
cmake --preset fuzz >/dev/null
cmake --build build/fuzz -j"$(nproc)" --target fuzz_session fuzz_core fuzz_cli fuzz_ndi
summary=build/fuzz/fuzz-summary.txt
: > "$summary"
total=0
for target in fuzz_session fuzz_core fuzz_cli fuzz_ndi; do
  work=$(pwd)/build/fuzz/run/$target
  rm -rf "$work" && mkdir -p "$work/corpus" "$work/artifacts"
  echo "== fuzz: $target for ${seconds} s"
  if ! ./build/fuzz/fuzz/$target -max_total_time="$seconds" -max_len=65536 -timeout=10 -rss_limit_mb=2048 \
        -print_final_stats=1 -artifact_prefix="$work/artifacts/" "$work/corpus" "$(pwd)/fuzz/corpus/$target" \
        > "$work/log.txt" 2>&1; then
    tail -40 "$work/log.txt" >&2
    echo "fuzz: $target found a problem; the input is in $work/artifacts/" >&2
    exit 1
  fi
  runs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$work/log.txt" | grep -oE '[0-9]+$')
  rate=$(grep -oE 'stat::average_exec_per_sec: *[0-9]+' "$work/log.txt" | grep -oE '[0-9]+$')
  cov=$(grep -oE 'cov: [0-9]+' "$work/log.txt" | tail -1 | grep -oE '[0-9]+')
  total=$((total + runs))
  echo "$target: $runs executions in $seconds s ($rate exec/s), edge coverage $cov" | tee -a "$summary"
done
echo "total: $total executions" | tee -a "$summary"
