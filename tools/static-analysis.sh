#!/usr/bin/env bash
# clang-tidy (.clang-tidy) and cppcheck over the shipped sources; zero findings allowed.
# Needs build/clang/compile_commands.json (`cmake --preset clang` configures it; no build needed).
set -euo pipefail
cd "$(dirname "$0")/.."
files=$(ls src/*/*.cpp tools/sawcal/*.cpp)
echo "== clang-tidy ($(echo "$files" | wc -l) files)"
# shellcheck disable=SC2086
echo "$files" | xargs -P"$(nproc)" -n1 clang-tidy -p build/clang --quiet > build/clang-tidy.log 2>/dev/null || true
findings=$(grep -cE ': (warning|error): ' build/clang-tidy.log || true)
if [ "$findings" != "0" ]; then
  grep -E ': (warning|error): ' build/clang-tidy.log >&2
  echo "static-analysis: clang-tidy reported $findings findings" >&2
  exit 1
fi
echo "== cppcheck"
cppcheck --quiet --enable=warning,style,performance,portability --std=c++17 --language=c++ \
  --inline-suppr --error-exitcode=1 --suppress=missingIncludeSystem --suppress=useStlAlgorithm \
  -I include -I src src tools/sawcal
echo "static-analysis: clang-tidy 0 findings, cppcheck 0 findings"
