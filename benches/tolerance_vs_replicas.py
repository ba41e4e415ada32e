#!/usr/bin/env python3
"""Does gravity.tolerance change P16's observables by more than the shake seed does?

Reads the series.csv of two campaign run directories made from configs/perera2016/tolerance/
(campaign-exact.json and campaign-tol.json: the same scenes and shake seeds, exact gravity and
gravity.tolerance 1e-3; or campaign-tight.json, 3e-4) and prints, per amplitude, the final small-particle count of each shell
and the three K-S p values (log10) for every replica, the spread (max - min) of the exact
replicas, and the change: the tolerance replicas' mean minus the exact replicas' mean. A change is
"inside" when it is no larger than the exact replicas' spread (or than the observable's
resolution, one particle or 0.01 in log10 p, where the replicas agree exactly). Granular piles are
chaotic, so a tolerance run is another realisation, not a perturbed copy: its replicas are
compared with the exact replicas as a group. Beside the rule, "t" is Welch's two-sample statistic
(the change over its standard error from both groups' sample variances; blank where both groups
agree exactly): with a handful of replicas a |t| beyond about 2.5 is a change the seed's noise
hardly explains.

usage: benches/tolerance_vs_replicas.py EXACT_RUN_DIR TOLERANCE_RUN_DIR
"""
import csv
import math
import sys
from collections import defaultdict

SHELLS = [f"small_shell_{k}" for k in range(1, 11)]
KS = ["ks_ls_p", "ks_l0_p", "ks_s0_p"]


def rows_by_step(run_dir):
    """{scene name: {step: row}} from a run directory's series.csv."""
    out = defaultdict(dict)
    with open(f"{run_dir}/series.csv") as f:
        for row in csv.DictReader(f):
            out[row["name"]][int(row["step"])] = row
    return out


def observables(row):
    out = {s: float(row[s]) for s in SHELLS}
    for k in KS:
        out[k] = math.log10(max(float(row[k]), 1e-300))
    return out


def welch_t(a, b):
    """Welch's t of mean(b) - mean(a); None where neither group varies (or a group has one run)."""
    if len(a) < 2 or len(b) < 2:
        return None
    var = lambda x: sum((v - sum(x) / len(x)) ** 2 for v in x) / (len(x) - 1)
    se2 = var(a) / len(a) + var(b) / len(b)
    if se2 == 0.0:
        return None
    return (sum(b) / len(b) - sum(a) / len(a)) / math.sqrt(se2)


def main(exact_dir, tol_dir):
    exact, tol = rows_by_step(exact_dir), rows_by_step(tol_dir)
    # Compare at the latest sample both campaigns have (the whole cycle once both are complete).
    steps = set.intersection(*(set(r) for r in list(exact.values()) + list(tol.values())))
    step = max(steps)
    groups = defaultdict(list)  # amplitude id -> [(replica, exact obs, tol obs)]
    # Scenes pair by run number and replica, whatever their names' prefixes ("exact06-r2" with
    # "tol06-r2" or "tight06-r2").
    key = lambda name: (name.rsplit("-r", 1)[0].lstrip("abcdefghijklmnopqrstuvwxyz"),
                        name.rsplit("-r", 1)[1])
    tol = {key(name): rows for name, rows in tol.items()}
    for name, rows in sorted(exact.items()):
        run, rep = key(name)
        twin = tol.get((run, rep))
        if twin is None:
            continue
        groups[run].append((rep, observables(rows[step]), observables(twin[step]), step, step))
    verdict = True
    for run, reps in sorted(groups.items()):
        print(f"\nrun {run} at step {reps[0][3]}, {len(reps)} replicas")
        width = 7 * len(reps) + 1
        print(f"{'observable':<14}{'exact replicas':>{width}}{'tolerance replicas':>{width}}"
              f"{'spread':>8}{'change':>8}{'t':>7}  inside")
        for key in SHELLS + KS:
            ex = [r[1][key] for r in reps]
            to = [r[2][key] for r in reps]
            spread = max(ex) - min(ex)
            change = sum(to) / len(to) - sum(ex) / len(ex)
            resolution = 1.0 if key in SHELLS else 0.01
            inside = abs(change) <= max(spread, resolution)
            verdict &= inside
            fmt = (lambda v: f"{v:6.0f}") if key in SHELLS else (lambda v: f"{v:6.2f}")
            name = key if key in SHELLS else f"log10 {key}"
            t = welch_t(ex, to)
            t_text = f"{t:7.2f}" if t is not None else " " * 7
            print(f"{name:<14}{' '.join(fmt(v) for v in ex):>{width}}"
                  f"{' '.join(fmt(v) for v in to):>{width}}"
                  f"{spread:>8.2f}{change:>8.2f}{t_text}  {'yes' if inside else 'NO'}")
    print(f"\nevery change inside the exact replicas' spread: {'yes' if verdict else 'no'}")
    return verdict


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
