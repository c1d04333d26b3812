#!/usr/bin/env bash
# A fuzz campaign, longer than CI's (tools/fuzz.sh runs 60 s per target): each
# target in turn for SECONDS on every core (libFuzzer's fork mode, one worker per
# core) under ASan+UBSan in the sanitizer tree, from the committed corpus; then
# the inputs that add coverage are merged back into fuzz/corpus/<target>/
# (libFuzzer -merge=1: the committed seeds are kept, a new input enters only if
# it reaches a feature the corpus does not). Commit the grown corpus afterwards.
#
#   bash tools/fuzz-campaign.sh [SECONDS] [TARGET...]      (default 600 s, every target)
#
# Writes build/sanitize/fuzz-campaign/summary.txt: per target the executions,
# the edge coverage and features reached, the inputs merged and the corpus size,
# and the findings. Any crash, leak, sanitizer finding or timeout fails the
# campaign after every target has run; the inputs are in
# build/sanitize/fuzz-campaign/<target>/artifacts/ and each becomes a regression
# input in fuzz/corpus/<target>/ and a test once it is fixed.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  listed=$(bash tools/fuzz-targets.sh)  # every target fuzz/CMakeLists.txt builds (fails if none)
  mapfile -t targets <<< "$listed"
fi
case "$seconds" in
  '' | *[!0-9]*) echo "fuzz-campaign: SECONDS must be a whole number, got '$seconds'" >&2; exit 64 ;;
esac
build=build/sanitize
root=$build/fuzz-campaign
cmake --preset sanitize >/dev/null
cmake --build "$build" -j"$(nproc)" --target "${targets[@]}"
mkdir -p "$root"
summary=$root/summary.txt
: > "$summary"
jobs=$(nproc)
failed=()

for target in "${targets[@]}"; do
  committed=$(pwd)/fuzz/corpus/$target
  if [ ! -d "$committed" ]; then
    echo "fuzz-campaign: no corpus folder $committed (unknown target '$target')" >&2
    exit 64
  fi
  work=$(pwd)/$root/$target
  rm -rf "$work" && mkdir -p "$work/corpus" "$work/artifacts"
  before=$(find "$committed" -type f | wc -l)
  echo "== fuzz-campaign: $target for $seconds s on $jobs workers"
  status=0
  "./$build/fuzz/$target" -fork="$jobs" -ignore_crashes=0 -ignore_timeouts=0 -ignore_ooms=0 \
    -max_total_time="$seconds" -max_len=65536 -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$work/artifacts/" "$work/corpus" "$committed" > "$work/log.txt" 2>&1 || status=$?
  # Fork mode's status lines: "#<executions>: cov: <edges> ft: <features> corp: <units> ...".
  last=$(grep -E '^#[0-9]+: cov: ' "$work/log.txt" | tail -1 || true)
  runs=$(sed -E 's/^#([0-9]+):.*/\1/' <<< "$last")
  cov=$(grep -oE 'cov: [0-9]+' <<< "$last" | grep -oE '[0-9]+' || true)
  ft=$(grep -oE 'ft: [0-9]+' <<< "$last" | grep -oE '[0-9]+' || true)
  findings=$(find "$work/artifacts" -type f | wc -l)
  if [ "$status" != 0 ] || [ "$findings" != 0 ]; then
    tail -40 "$work/log.txt" >&2
    failed+=("$target")
  fi
  # Merge: only inputs that reach a feature the committed corpus does not.
  "./$build/fuzz/$target" -merge=1 -max_len=65536 -timeout=10 -rss_limit_mb=2048 \
    "$committed" "$work/corpus" > "$work/merge.txt" 2>&1
  after=$(find "$committed" -type f | wc -l)
  echo "$target: ${runs:-0} executions in $seconds s on $jobs workers, edge coverage ${cov:-?}, features ${ft:-?}," \
    "$((after - before)) inputs merged (corpus $before -> $after), $findings finding(s)" | tee -a "$summary"
done

if [ ${#failed[@]} -ne 0 ]; then
  echo "fuzz-campaign: findings in ${failed[*]}; see $root/<target>/artifacts/" >&2
  exit 1
fi
