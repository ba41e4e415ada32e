#!/usr/bin/env python3
"""How fast does held gravity's error grow, and how much would two other ways of holding it save?

Reads the NumPy snapshots of one scene of a run directory taken at a steady cadence (a settle
with "snapshot_format": "npy" and a small "snapshot_every", e.g. 16 steps), takes the exact
softened direct sum (docs/MODEL.md sec. 6) for a random sample of particles at each snapshot,
and prints, for a hold of h steps ending at step 2h, the largest error over the sample (over the
sample's rms acceleration at the start) of four ways to stand in for the fresh sum at step 2h:

- held: the evaluation at step h (the engine's hold under `gravity.tolerance`);
- extrapolated: linear in time from the evaluations at 0 and h, 2 a(h) - a(0);
- near fresh, far held: the pairs closer than NEAR x (s_i + s_j) at step 0 summed afresh, the
  rest held from step h;
- near fresh, far extrapolated: the same with the rest extrapolated.

The error the engine's budget sees is the largest over every particle, so the sample's largest
understates it; the ratios between the columns are what this measures.

Needs numpy (pip install numpy). Two minutes for 1000 sampled particles of 10^5.

usage: benches/held_gravity_growth.py RUN_DIR [--scene NAME] [--sample 1000] [--near 2.0]
"""
import argparse
import glob
import os
import re

import numpy as np


def snapshots(run_dir, scene):
    found = {}
    for path in glob.glob(os.path.join(run_dir, "snapshots", "*.npy")):
        m = re.fullmatch(r"(.+)-(\d{10})\.npy", os.path.basename(path))
        if m and (scene is None or m.group(1) == scene):
            found.setdefault(m.group(1), {})[int(m.group(2))] = path
    if scene is not None and not found:
        raise SystemExit(f"{run_dir}: no NumPy snapshots of a scene named {scene}")
    if len(found) != 1:
        raise SystemExit(f"{run_dir}: name one scene with --scene (found {sorted(found)})")
    return found.popitem()


def load(path):
    a = np.load(path)
    return np.stack([a["x"], a["y"], a["z"]], 1), a["radius"], a["mass"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--scene")
    ap.add_argument("--sample", type=int, default=1000)
    ap.add_argument("--near", type=float, default=2.0)
    args = ap.parse_args()
    name, by_step = snapshots(args.run_dir, args.scene)
    steps = sorted(by_step)
    start = steps[0]
    # Holds of h steps: evaluations at start, start + h and start + 2h, all among the snapshots.
    holds = [s - start for s in steps[1:] if start + 2 * (s - start) in by_step]
    if not holds:
        raise SystemExit(f"{args.run_dir}: no snapshots at start + h and start + 2h for any h")
    pos0, rad, mass = load(by_step[start])
    n = len(rad)
    sample = np.random.default_rng(1).choice(n, min(args.sample, n), replace=False)
    near = {}
    for i in sample:
        d = np.sqrt(((pos0 - pos0[i]) ** 2).sum(1))
        near[i] = np.nonzero((d < args.near * (rad[i] + rad)) & (np.arange(n) != i))[0]

    def fields(step):
        pos = load(by_step[step])[0]
        full, part = [], []
        for i in sample:
            rho = pos - pos[i]
            d = np.maximum(np.sqrt((rho ** 2).sum(1)), rad[i] + rad)
            w = mass / d ** 3
            w[i] = 0.0
            t = rho * w[:, None]
            full.append(t.sum(0))
            part.append(t[near[i]].sum(0))
        return np.array(full), np.array(part)

    wanted = sorted({start} | {start + h for h in holds} | {start + 2 * h for h in holds})
    a = {s: fields(s) for s in wanted}
    rms = np.sqrt((a[start][0] ** 2).sum(1).mean())

    def worst(x):
        return np.sqrt((x ** 2).sum(1)).max() / rms

    print(f"scene {name}: {n} particles, {len(sample)} sampled, near = {args.near} x (s_i + s_j) "
          f"({np.mean([len(v) for v in near.values()]):.1f} pairs a particle)")
    print("| hold (steps) | held | extrapolated | near fresh, far held | near fresh, far extrapolated |")
    print("|---|---|---|---|---|")
    for h in holds:
        (f0, n0), (f1, n1), (f2, n2) = a[start], a[start + h], a[start + 2 * h]
        far0, far1, far2 = f0 - n0, f1 - n1, f2 - n2
        print(f"| {h} | {worst(f2 - f1):.2e} | {worst(f2 - (2 * f1 - f0)):.2e} | "
              f"{worst(far2 - far1):.2e} | {worst(far2 - (2 * far1 - far0)):.2e} |")


if __name__ == "__main__":
    main()
