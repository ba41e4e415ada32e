#!/usr/bin/env python3
"""P16's observables at the end of every settle, shake by shake, for the scenes of run series.

For each scene of each series.csv given (a run directory's, or a copy in results/): at the end of
each 200,000-step settle, the large-against-small K-S p (log10), the small particles in the two
central shells (1-2) and the two outer ones (9-10), and the kinetic energy, so that runs carried
to different numbers of shakes, or made with different gravity settings, can be set side by
side at the same shake. Prints a markdown table per scene.

usage: configs/perera2016/shake_table.py SERIES.csv [SERIES.csv ...] [--every K]
       (--every K: every K-th shake only; the last one reached is always printed)
"""
import csv
import math
import sys
from collections import defaultdict

SETTLE = 200_000


def main(paths, every):
    for path in paths:
        by_scene = defaultdict(dict)
        with open(path) as f:
            for row in csv.DictReader(f):
                by_scene[row["name"]][int(row["step"])] = row
        for name, rows in sorted(by_scene.items()):
            shakes = sorted(s // SETTLE for s in rows if s % SETTLE == 0)
            if not shakes:
                continue
            last = shakes[-1]
            print(f"\n{name} ({path}), {last} shakes\n")
            print("| shake | log10 p (large vs small) | small in shells 1-2 | small in shells 9-10 | kinetic energy (J) |")
            print("|---|---|---|---|---|")
            for k in shakes:
                if k % every and k != last:
                    continue
                r = rows[k * SETTLE]
                centre = float(r["small_shell_1"]) + float(r["small_shell_2"])
                outer = float(r["small_shell_9"]) + float(r["small_shell_10"])
                p = math.log10(max(float(r["ks_ls_p"]), 1e-300))
                print(f"| {k} | {p:.2f} | {centre:.0f} | {outer:.0f} | {float(r['kinetic_translational']):.3g} |")


if __name__ == "__main__":
    args = sys.argv[1:]
    every = 1
    if "--every" in args:
        i = args.index("--every")
        every = int(args[i + 1])
        del args[i:i + 2]
    if not args:
        sys.exit(__doc__)
    main(args, every)
