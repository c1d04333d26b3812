#!/usr/bin/env bash
# Builds the libFuzzer targets in the sanitizer tree (preset sanitize: Clang 14,
# ASan+UBSan, -O1 with assertions) and runs each for a bounded time
# (SAWCAL_FUZZ_SECONDS, default 60) from its committed corpus, as many targets at
# once as there are cores. Any crash, leak, sanitizer finding or timeout fails.
# New inputs go to a scratch corpus in the build folder, never into fuzz/corpus/.
# Writes build/sanitize/fuzz-summary.txt (executions per target: they vary with
# the machine's load, so they are reported, never compared).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${SAWCAL_FUZZ_SECONDS:-60}
build=build/sanitize
listed=$(bash tools/fuzz-targets.sh)  # every target fuzz/CMakeLists.txt builds (fails if none)
mapfile -t targets <<< "$listed"
cmake --preset sanitize >/dev/null
cmake --build "$build" -j"$(nproc)" --target "${targets[@]}"
summary=$build/fuzz-summary.txt
: > "$summary"

run_one() {  # target: runs it, leaves its log; exit status of libFuzzer
  local target=$1 work=$(pwd)/$build/fuzz-run/$1
  rm -rf "$work" && mkdir -p "$work/corpus" "$work/artifacts"
  "./$build/fuzz/$target" -max_total_time="$seconds" -max_len=65536 -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$work/artifacts/" "$work/corpus" "$(pwd)/fuzz/corpus/$target" \
    > "$work/log.txt" 2>&1
}

parallel=$(nproc)
failed=0
for ((i = 0; i < ${#targets[@]}; i += parallel)); do
  batch=("${targets[@]:i:parallel}")
  echo "== fuzz: ${batch[*]} for ${seconds} s each, at once"
  pids=()
  for target in "${batch[@]}"; do
    run_one "$target" &
    pids+=($!)
  done
  for k in "${!pids[@]}"; do
    if ! wait "${pids[$k]}"; then
      target=${batch[$k]}
      tail -40 "$build/fuzz-run/$target/log.txt" >&2
      echo "fuzz: $target found a problem; the input is in $build/fuzz-run/$target/artifacts/" >&2
      failed=1
    fi
  done
done
[ "$failed" = 0 ] || exit 1

total=0
for target in "${targets[@]}"; do
  log=$build/fuzz-run/$target/log.txt
  runs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$')
  rate=$(grep -oE 'stat::average_exec_per_sec: *[0-9]+' "$log" | grep -oE '[0-9]+$')
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+')
  total=$((total + runs))
  echo "$target: $runs executions in $seconds s ($rate exec/s), edge coverage $cov" | tee -a "$summary"
done
echo "total: $total executions" | tee -a "$summary"
