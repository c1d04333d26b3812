#!/usr/bin/env bash
# Prints the fuzz targets, one per line: those fuzz/CMakeLists.txt builds (its
# `foreach(target ...)` list), so that tools/fuzz.sh and tools/fuzz-campaign.sh
# run every target the build has and a new one needs no second list. Fails when
# the list is not found, or a target has no committed corpus fuzz/corpus/<target>/.
set -euo pipefail
cd "$(dirname "$0")/.."
line=$(grep -E '^foreach\(target fuzz_[a-z_ ]+\)$' fuzz/CMakeLists.txt || true)
if [ -z "$line" ]; then
  echo "fuzz-targets: no 'foreach(target fuzz_...)' line in fuzz/CMakeLists.txt" >&2
  exit 1
fi
line=${line#foreach(target }
for target in ${line%)}; do
  if [ ! -d "fuzz/corpus/$target" ]; then
    echo "fuzz-targets: $target has no corpus fuzz/corpus/$target/" >&2
    exit 1
  fi
  echo "$target"
done
