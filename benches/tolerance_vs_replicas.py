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
agree exactly), "p" its two-sided p value (Welch-Satterthwaite degrees of freedom).

The verdict that decides a default is the test: Welch's t per observable, with Holm's correction
for the number of observables compared, at a family-wise error rate of 5 %: the tolerance changes
an amplitude's observables when any Holm-adjusted p is below 0.05. Under no change at all this
test fails at most 5 % of the time; the spread rule above is printed beside it for the record.

With --null the script applies the spread rule to the exact replicas alone: every way of taking
three of them as the reference and the other three as the candidate (six or more replicas). The
share of splits that fail is the rule's failure rate when nothing has changed.

usage: benches/tolerance_vs_replicas.py EXACT_RUN_DIR TOLERANCE_RUN_DIR
       benches/tolerance_vs_replicas.py --null EXACT_RUN_DIR
"""
import csv
import itertools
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


def mean(x):
    return sum(x) / len(x)


def var(x):
    return sum((v - mean(x)) ** 2 for v in x) / (len(x) - 1)


def welch(a, b):
    """Welch's t of mean(b) - mean(a) and its two-sided p; None where neither group varies (or a
    group has one run)."""
    if len(a) < 2 or len(b) < 2:
        return None
    va, vb = var(a) / len(a), var(b) / len(b)
    se2 = va + vb
    if se2 == 0.0:
        return None
    t = (mean(b) - mean(a)) / math.sqrt(se2)
    df = se2 ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    # Two-sided p of Student's t: the regularised incomplete beta I_x(df/2, 1/2), x = df/(df+t^2).
    return t, incomplete_beta(df / 2.0, 0.5, df / (df + t * t))


def incomplete_beta(a, b, x):
    """Regularised incomplete beta function I_x(a, b) by its continued fraction (modified Lentz)."""
    if x <= 0.0 or x >= 1.0:
        return max(0.0, min(1.0, x))
    if x > (a + 1.0) / (a + b + 2.0):  # the fraction converges fast only below this point
        return 1.0 - incomplete_beta(b, a, 1.0 - x)
    log_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                 + a * math.log(x) + b * math.log(1.0 - x))
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    f = d
    for m in range(1, 300):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            f *= c * d
        if abs(c * d - 1.0) < 1e-14:
            break
    return math.exp(log_front) * f / a


def holm(p_values):
    """Holm's step-down adjustment: the adjusted p of each of m p values, in their order."""
    order = sorted(range(len(p_values)), key=lambda i: p_values[i])
    adjusted, running = [1.0] * len(p_values), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p_values) - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


def spread_rule(ex, to, key):
    """The spread rule: the change of means within the exact replicas' range (or resolution)."""
    resolution = 1.0 if key in SHELLS else 0.01
    return abs(mean(to) - mean(ex)) <= max(max(ex) - min(ex), resolution)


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
    spread_verdict, test_verdict = True, True
    for run, reps in sorted(groups.items()):
        print(f"\nrun {run} at step {reps[0][3]}, {len(reps)} replicas")
        width = 7 * len(reps) + 1
        print(f"{'observable':<14}{'exact replicas':>{width}}{'tolerance replicas':>{width}}"
              f"{'spread':>8}{'change':>8}{'t':>7}{'p':>7}{'Holm p':>8}  inside")
        rows = []
        for key in SHELLS + KS:
            ex = [r[1][key] for r in reps]
            to = [r[2][key] for r in reps]
            rows.append((key, ex, to, welch(ex, to)))
        tested = [i for i, r in enumerate(rows) if r[3] is not None]
        adjusted = dict(zip(tested, holm([rows[i][3][1] for i in tested])))
        for i, (key, ex, to, tp) in enumerate(rows):
            inside = spread_rule(ex, to, key)
            spread_verdict &= inside
            fmt = (lambda v: f"{v:6.0f}") if key in SHELLS else (lambda v: f"{v:6.2f}")
            name = key if key in SHELLS else f"log10 {key}"
            stats = (f"{tp[0]:7.2f}{tp[1]:7.3f}{adjusted[i]:8.3f}" if tp is not None
                     else " " * 22)
            print(f"{name:<14}{' '.join(fmt(v) for v in ex):>{width}}"
                  f"{' '.join(fmt(v) for v in to):>{width}}"
                  f"{max(ex) - min(ex):>8.2f}{mean(to) - mean(ex):>8.2f}{stats}"
                  f"  {'yes' if inside else 'NO'}")
        smallest = min(adjusted.values(), default=1.0)
        changed = smallest < 0.05
        test_verdict &= not changed
        print(f"smallest Holm-adjusted p {smallest:.3f} over {len(tested)} tested observables: "
              f"{'a change' if changed else 'no change'} at a family-wise error rate of 5 %")
    print(f"\nevery change inside the exact replicas' spread: {'yes' if spread_verdict else 'no'}")
    print(f"the test (Welch, Holm, 5 %) finds a change: {'no' if test_verdict else 'yes'}")
    return test_verdict


def null(exact_dir):
    """The spread rule applied to the exact replicas alone, over every three-against-three split."""
    exact = rows_by_step(exact_dir)
    step = max(set.intersection(*(set(r) for r in exact.values())))
    by_run = defaultdict(list)
    for name, rows in sorted(exact.items()):
        by_run[name.rsplit("-r", 1)[0]].append(observables(rows[step]))
    for run, reps in sorted(by_run.items()):
        if len(reps) < 6:
            print(f"{run}: {len(reps)} replicas, the null check needs six or more")
            continue
        failed, splits = 0, 0
        for ref in itertools.combinations(range(len(reps)), 3):
            for cand in itertools.combinations([i for i in range(len(reps)) if i not in ref], 3):
                outside = [key for key in SHELLS + KS
                           if not spread_rule([reps[i][key] for i in ref],
                                              [reps[i][key] for i in cand], key)]
                splits += 1
                failed += bool(outside)
        print(f"{run} at step {step}, {len(reps)} exact replicas: the spread rule fails "
              f"{failed} of {splits} three-against-three splits of the exact sum against itself "
              f"({100.0 * failed / splits:.0f} %)")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--null":
        null(sys.argv[2])
    elif len(sys.argv) == 3:
        main(sys.argv[1], sys.argv[2])
    else:
        sys.exit(__doc__)
