#!/usr/bin/env python3
"""Compares a sawcal result document with a simulated truth document.

Prints one line per calibrated quantity: translation error in mm and, for poses,
rotation error in degrees; for the saw frame also the blade-normal angle.
With --max-mm, exits 1 when any tooth point is further than that from the truth.
Standard library only."""

import argparse
import json
import math
import sys


def rot(m):
    return [row[:3] for row in m[:3]]


def col(r, j):
    return [r[i][j] for i in range(3)]


def angle_between_rotations(a, b):
    # trace(aᵀ b) = 1 + 2 cos θ
    tr = sum(a[i][j] * b[i][j] for i in range(3) for j in range(3))
    return math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1.0) / 2.0))))


def dist(p, q):
    return math.dist(p, q)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("result")
    ap.add_argument("truth")
    ap.add_argument("--max-mm", type=float, default=None)
    args = ap.parse_args()
    with open(args.result, encoding="utf-8") as f:
        r = json.load(f)
    with open(args.truth, encoding="utf-8") as f:
        t = json.load(f)
    print(f"{'quantity':<18}{'error mm':>12}{'error deg':>12}")
    for key in ("base_T_tracker", "flange_T_marker", "flange_T_saw"):
        dt = dist([row[3] for row in r[key][:3]], [row[3] for row in t[key][:3]])
        dr = angle_between_rotations(rot(r[key]), rot(t[key]))
        print(f"{key:<18}{dt:>12.4f}{dr:>12.4f}")
    print(f"{'probe_tip':<18}{dist(r['probe_tip'], t['probe_tip']):>12.4f}")
    worst = 0.0
    for p in ("p1", "p2", "p3"):
        e = dist(r["teeth"][p]["flange_p"], t["teeth"][p]["flange_p"])
        worst = max(worst, e)
        print(f"{'tooth ' + p:<18}{e:>12.4f}")
    n_r = col(rot(r["flange_T_saw"]), 1)
    n_t = col(rot(t["flange_T_saw"]), 1)
    cos = max(-1.0, min(1.0, sum(a * b for a, b in zip(n_r, n_t))))
    print(f"{'blade normal':<18}{'':>12}{math.degrees(math.acos(cos)):>12.4f}")
    if args.max_mm is not None and worst > args.max_mm:
        print(f"compare: tooth point {worst:.4f} mm from the truth, more than {args.max_mm} mm", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
