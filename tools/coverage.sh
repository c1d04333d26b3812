#!/usr/bin/env bash
# Coverage build (GCC --coverage -O1, see CMakeLists.txt), the whole test suite, lcov/genhtml report
# of src/ and include/ only, and the gates of tools/coverage_gate.py.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
out=build/coverage-report
cmake --preset coverage >/dev/null
if ! cmake --build build/coverage -j"$(nproc)" > build/coverage-build.log 2>&1; then
  tail -60 build/coverage-build.log >&2
  echo "coverage: the build failed (whole log: build/coverage-build.log)" >&2
  exit 1
fi
find build/coverage -name '*.gcda' -delete
ctest --test-dir build/coverage --output-on-failure -j"$(nproc)"
rm -rf "$out" && mkdir -p "$out"
rc=(--rc lcov_branch_coverage=1 --rc geninfo_no_exception_branch=1)
lcov --quiet --capture --directory build/coverage --output-file "$out/all.info" "${rc[@]}" 2> >(grep -v 'redefined at' >&2)
lcov --quiet --extract "$out/all.info" "$root/src/*" "$root/include/*" --output-file "$out/own.info" "${rc[@]}"
genhtml --quiet --branch-coverage --output-directory "$out/html" "$out/own.info" "${rc[@]}" >/dev/null
python3 tools/coverage_gate.py build/coverage --root "$root" --summary "$out/summary.json" --uncovered "$out/uncovered.txt"
echo "coverage: report in $out/html/index.html"
