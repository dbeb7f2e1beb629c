#!/usr/bin/env python3
"""Paired differences between rows of two `isac run --rounds` files, round by round.

    python3 results/logs/paired/paired_across.py A_rounds.csv B_rounds.csv PAIR [PAIR ...]

PAIR is `METHOD:COMP_DIMS[:SEARCH[:LOSS[:DELAY[:THRESHOLD]]]]=...`, a row of A
and a row of B, each the online row with those coordinates
(`ae:2;1;1;0=pca:4;0;0;0`; SEARCH empty for a sweep point; LOSS, DELAY and
THRESHOLD as in the files' `loss`, `delay` and `threshold` columns, empty on an
ideal link: `pca:4:::=pca:4::0.2:0`). A and B may be one file. Prints, per pair and level (L2 state_mse, L3
lqr_cost), each row's mean over its bounded rounds, and over the rounds where
both are bounded the mean and standard error of A - B, its median, and in how
many rounds A is below B. The two configs must
share seed, plant, sensors and [simulation] (docs/outputs.md, Rounds CSV);
the script checks only that both rows have the same number of rounds.
"""
import csv
import math
import statistics
import sys


def row(path, spec):
    method, comp, *rest = spec.split(":")
    rest += [""] * (4 - len(rest))
    want = (method, "online", comp, *rest[:4])
    out = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            have = (r["method"], r["mode"], r["comp_dims"], r["search"])
            have += tuple(r.get(c, "") for c in ("loss", "delay", "threshold"))
            if have == want:
                out[int(r["round"])] = r
    if not out:
        sys.exit(f"{path}: no online row {spec}")
    return out


def values(rounds, col):
    return [float(rounds[i][col]) if rounds[i][col] else None for i in sorted(rounds)]


def mean_se(v):
    n = len(v)
    m = sum(v) / n
    return m, math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1) / n)


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    a_path, b_path, pairs = sys.argv[1], sys.argv[2], sys.argv[3:]
    print(f"A = {a_path}, B = {b_path}")
    for pair in pairs:
        sa, sb = pair.split("=")
        a, b = row(a_path, sa), row(b_path, sb)
        if len(a) != len(b):
            sys.exit(f"{pair}: {len(a)} rounds against {len(b)}")
        for col in ("state_mse", "lqr_cost"):
            va, vb = values(a, col), values(b, col)
            d = [x - y for x, y in zip(va, vb) if x is not None and y is not None]
            ma = mean_se([x for x in va if x is not None])[0]
            mb = mean_se([y for y in vb if y is not None])[0]
            md, se = mean_se(d)
            below = sum(x < 0 for x in d)
            print(
                f"{sa:>22} - {sb:<22} {col:>9}: {ma:.4f} - {mb:.4f}: {md:+.4f} +- {se:.4f}"
                f" ({len(d)} rounds; median {statistics.median(d):+.4f}; A < B in {below})"
            )


main()
