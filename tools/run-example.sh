#!/usr/bin/env bash
# Main job: install, build, and calibrate the bundled example session
# (examples/session.json, simulated with 0.1 mm / 0.1° tracker noise; its truth
# is examples/truth.json). Prints the verdict and its checks, the saw pose, the
# error figures and the comparison with the truth, and ends with the report
# build/example/report.html (tools/sawcal-report).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh run
cmake --preset release >/dev/null
cmake --build build/release --target sawcal -j"$(nproc)"
mkdir -p build/example
# Exit 0: accepted; exit 5: computed and written, but at least one acceptance
# check fails (the bundled example's three teeth, a few mm apart, cannot fix the
# blade normal within the 1 degree default: that verdict is shown as it is).
rc=0
./build/release/sawcal calibrate examples/session.json -o build/example/result.json || rc=$?
if [ "$rc" -ne 0 ] && [ "$rc" -ne 5 ]; then
  echo "run-example: sawcal calibrate failed with exit $rc" >&2
  exit "$rc"
fi
python3 - build/example/result.json <<'PY'
import json, math, sys
r = json.load(open(sys.argv[1]))
print(f"verdict: {'ACCEPTED' if r['accepted'] else 'NOT ACCEPTED'} (limits: {r['acceptance']['limits_source']})")
for c in r["acceptance"]["checks"]:
    value = "not computed" if c["value"] is None else f"{c['value']:.4g} {c['unit']}"
    bound = "<=" if c["bound"] == "at_most" else ">="
    print(f"  {'pass' if c['passed'] else 'FAIL'}  {c['name']}: {value} (limit {bound} {c['limit']:g} {c['unit']})")
print("flange_T_saw (saw pose in the flange frame, mm):")
for row in r["flange_T_saw"]:
    print("  " + "  ".join(f"{v:11.5f}" for v in row))
u = r.get("uncertainty") or {}
print(f"estimator: {r['estimator']} (stepwise tooth method / initial value: {r['tspp_method']})")
for p in ("p1", "p2", "p3"):
    t = r["teeth"][p]
    sd = f", sd {u['teeth'][p]['sd_mm']:.3f} mm (95 % radius {u['teeth'][p]['r95_mm']:.3f})" if u else ""
    print(f"tooth {p}: flange_p = {', '.join(f'{v:.4f}' for v in t['flange_p'])} mm{sd}, "
          f"eq.17 metric {t['metric_mm']:.4f} mm")
if u:
    print(f"blade normal: sd {u['blade_normal']['sd_deg']:.2f} deg (95 % cone {u['blade_normal']['r95_deg']:.2f}); "
          f"fit: variance factor {u['variance_factor']:.3f}, chi2 p {u['chi2_p']:.3f}"
          f"{' (covariance scaled)' if u['scaled'] else ''}")
he = r["hand_eye"]
print(f"hand-eye ({he['solver']}, {he['stations']} stations): residual RMS {he['residual_rms_mm']:.4f} mm, "
      f"{he['residual_rms_deg']:.4f} deg")
pv = r["pivot"]
print(f"pivot ({pv['samples']} samples): mean error {pv['mean_error_mm']:.4f} mm, RMS {pv['rms_error_mm']:.4f} mm")
PY
echo "against the simulated truth (examples/truth.json):"
python3 tools/compare_truth.py build/example/result.json examples/truth.json --max-mm 1.5
tools/sawcal-report build/example/result.json -o build/example/report.html
echo "full result: build/example/result.json"
echo "report to read and sign: build/example/report.html (verdict first; open it in any browser)"
