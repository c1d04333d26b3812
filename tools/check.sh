#!/usr/bin/env bash
# Every check: install, build with GCC and Clang (warnings are errors), run the
# unit, property and tool tests, rebuild the traceability matrix from the test
# results, and print a summary. Exits non-zero on the first failing gate.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
jobs=$(nproc)
start=$(date +%s)
summary=()

bash tools/install-deps.sh

build_and_test() {  # preset
  local preset=$1
  echo "== build and test: $preset"
  rm -rf "build/$preset/test-results"
  cmake --preset "$preset" >/dev/null
  cmake --build "build/$preset" -j"$jobs"
  ctest --test-dir "build/$preset" --output-on-failure -j"$jobs"
}

build_and_test gcc
summary+=("gcc: build (-Werror) and ctest passed")
build_and_test clang
summary+=("clang: build (-Werror) and ctest passed")

echo "== traceability"
python3 tools/trace.py --results build/gcc/test-results/*.xml --out traceability \
  --link "test results (JUnit XML) are in build/gcc/test-results=../build/gcc/test-results"
if [ "${CI:-}" = "true" ] && ! git diff --quiet -- traceability; then
  echo "check: traceability/ differs from the committed matrix; regenerate it with tools/check.sh and commit it" >&2
  git --no-pager diff --stat -- traceability >&2
  exit 1
fi
if ! git diff --quiet -- traceability 2>/dev/null; then
  echo "check: note: traceability/ was regenerated; commit it (CI fails on a stale matrix)"
fi

tests=$(python3 - build/gcc/test-results/*.xml <<'PY'
import sys, xml.etree.ElementTree as ET
n = f = 0
for p in sys.argv[1:]:
    for c in ET.parse(p).iter("testcase"):
        n += 1
        f += 1 if c.find("failure") is not None else 0
print(f"{n - f} passed, {f} failed")
PY
)
reqs=$(cat requirements/*.md | grep -c '^`req~')
end=$(date +%s)
echo
echo "== summary"
for s in "${summary[@]}"; do echo "- $s"; done
echo "- requirements traced: $reqs (matrix: traceability/matrix.md, traceability/matrix.html)"
echo "- time: $((end - start)) s"
echo "gtest: $tests"
