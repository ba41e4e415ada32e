#!/usr/bin/env python3
"""Does gravity.tolerance change P16's observables by more than the shake seed does?

Reads the series.csv of two campaign run directories made from configs/perera2016/tolerance/
(campaign-exact.json and campaign-tol.json: the same scenes and shake seeds, exact gravity and
gravity.tolerance 1e-3) and prints, per amplitude, the final small-particle count of each shell
and the three K-S p values (log10) for every replica, the spread (max - min) of the exact
replicas, and the change tolerance - exact of each replica pair. A change is "inside" when it is
no larger than the exact replicas' spread.

usage: benches/tolerance_vs_replicas.py EXACT_RUN_DIR TOLERANCE_RUN_DIR
"""
import csv
import math
import sys
from collections import defaultdict

SHELLS = [f"small_shell_{k}" for k in range(1, 11)]
KS = ["ks_ls_p", "ks_l0_p", "ks_s0_p"]


def final_rows(run_dir):
    last = {}
    with open(f"{run_dir}/series.csv") as f:
        for row in csv.DictReader(f):
            last[row["name"]] = row
    return last


def observables(row):
    out = {s: float(row[s]) for s in SHELLS}
    for k in KS:
        out[k] = math.log10(max(float(row[k]), 1e-300))
    return out


def main(exact_dir, tol_dir):
    exact, tol = final_rows(exact_dir), final_rows(tol_dir)
    groups = defaultdict(list)  # amplitude id -> [(replica, exact obs, tol obs)]
    for name, row in sorted(exact.items()):
        base, rep = name.rsplit("-r", 1)
        run = base.replace("exact", "")
        twin = tol.get(f"tol{run}-r{rep}")
        if twin is None:
            continue
        groups[run].append((rep, observables(row), observables(twin), row["step"], twin["step"]))
    verdict = True
    for run, reps in sorted(groups.items()):
        print(f"\nrun {run} (step {reps[0][3]} exact, {reps[0][4]} tolerance), {len(reps)} replicas")
        print(f"{'observable':<14}{'exact replicas':>26}{'spread':>9}{'tolerance - exact':>26}  inside")
        for key in SHELLS + KS:
            ex = [r[1][key] for r in reps]
            ch = [r[2][key] - r[1][key] for r in reps]
            spread = max(ex) - min(ex)
            inside = all(abs(c) <= spread for c in ch)
            verdict &= inside
            fmt = (lambda v: f"{v:6.0f}") if key in SHELLS else (lambda v: f"{v:6.2f}")
            name = key if key in SHELLS else f"log10 {key}"
            print(f"{name:<14}{' '.join(fmt(v) for v in ex):>26}{fmt(spread):>9}"
                  f"{' '.join(fmt(c) for c in ch):>26}  {'yes' if inside else 'NO'}")
    print(f"\nevery change inside the exact replicas' spread: {'yes' if verdict else 'no'}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
