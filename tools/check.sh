#!/usr/bin/env bash
# Every check: install, build with GCC and Clang (warnings are errors), run the
# unit, property and tool tests, the coverage gates, the suite under ASan+UBSan,
# the fuzzers, clang-tidy and cppcheck, rebuild the traceability matrix from the
# test results, and print a summary. Exits non-zero on the first failing gate.
# SAWCAL_QUICK=1 (developers only; CI ignores it) runs just what the committed
# matrix depends on (GCC tests, coverage, trace), to regenerate it quickly.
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
summary+=("gcc 12: build (-Werror) and ctest passed")
quick=${SAWCAL_QUICK:-0}
[ "${CI:-}" = "true" ] && quick=0
if [ "$quick" != "1" ]; then
build_and_test clang
summary+=("clang 14: build (-Werror) and ctest passed")
fi

echo "== coverage"
bash tools/coverage.sh
cov=$(python3 -c "import json; d = json.load(open('build/coverage-report/summary.json')); print('functions %s%%, lines %s%%, branches %s%% (%s exclusion markers)' % (d['functions']['percent'], d['lines']['percent'], d['branches']['percent'], d['exclusion_markers']))")
summary+=("coverage (gates 100/100/90): $cov")

if [ "$quick" != "1" ]; then
echo "== sanitizers"
build_and_test sanitize
summary+=("ASan+UBSan: every ctest passed with no finding")

echo "== fuzzing"
bash tools/fuzz.sh
summary+=("fuzzing (${SAWCAL_FUZZ_SECONDS:-60} s per target, ASan+UBSan): $(tail -1 build/fuzz/fuzz-summary.txt), no finding")

echo "== benchmarks (build and a short smoke run; figures: see the README)"
cmake --preset release >/dev/null
cmake --build build/release --target sawcal_bench -j"$jobs"
./build/release/bench/sawcal_bench --benchmark_filter='/10$' --benchmark_min_time=0.01 >/dev/null
summary+=("benchmarks: sawcal_bench built (Release) and ran on 10 stations")

echo "== static analysis"
bash tools/static-analysis.sh
summary+=("static analysis: clang-tidy 0 findings, cppcheck 0 findings")
else
summary+=("QUICK MODE: clang, sanitizers, fuzzing and static analysis skipped")
fi

echo "== traceability"
python3 tools/trace.py --results build/gcc/test-results/*.xml --out traceability \
  --extra "coverage=$cov" \
  --extra "deviations=$(grep -cE '^\| DEV-[0-9]+' requirements/coding-standard.md) (requirements/coding-standard.md)" \
  --link "coverage report (lcov/genhtml, after tools/check.sh)=../build/coverage-report/html/index.html"
if [ "${CI:-}" = "true" ] && ! git diff --quiet -- traceability; then
  echo "check: traceability/ differs from the committed matrix; regenerate it with tools/check.sh and commit it" >&2
  git --no-pager diff -- traceability | head -40 >&2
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
echo "- requirements traced: $reqs, all covered by passing tests (traceability/matrix.md, traceability/matrix.html)"
echo "- property tests: $(grep -c '<testcase' build/gcc/test-results/sawcal_property_tests.xml) properties x 200 cases (RC_PARAMS seed=20261212)"
echo "- deviations: $(grep -cE '^\| DEV-[0-9]+' requirements/coding-standard.md) records in requirements/coding-standard.md"
echo "- time: $((end - start)) s"
echo "gtest: $tests"
