#!/usr/bin/env python3
"""Form the shipped 10^5-particle piles again, from nothing: pile_bidisperse.csv.gz (stages 1-2)
and pile_bidisperse_relaxed.csv.gz (stage 3 on top).

1. Collapse: formation_bidisperse_fast.json (G x 10, a 4650 m ball) for 8000 steps.
2. Relax at the true G by quenching: short settles of shake_bidisperse.json's scene, each from the
   last one's end with every velocity set to zero (16 of 60 steps, then 10 of 200), which lets the
   pile shed the collapse's compression without bouncing.
3. Compact it: the protocol step "relax" (stopped whenever its kinetic energy passes a peak), first
   3000 steps at the scene's gravity.tolerance 1e-3, then 36,000 more at 1e-2 (a cheaper
   tree, five times the steps per second), each from the last one's end at rest.
Each stage's end is written centred on the centre of mass, at rest, positions to 0.1 mm, in Morton
(Z-curve) order of position, gzipped. The order changes no physics; it puts neighbours at nearby
ids, which halves the CPU engine's contact work per step at this size (memory locality).
About 3 h on 2 cores (CPU engine). Usage: configs/large/make_pile.py RUBBLEPILE WORK_DIR
A particle file put in Morton order (ids renumbered): configs/large/make_pile.py --sort IN OUT
"""
import csv, gzip, json, pathlib, subprocess, sys

HERE = pathlib.Path(__file__).resolve().parent
QUENCHES = [(60, 16), (200, 10)]  # (steps per settle, how many settles)
RELAXES = [(1e-3, 3000), (1e-2, 36000)]  # (gravity.tolerance, relax steps)


MORTON_BITS = 21  # per axis: 63-bit keys


def spread(v):
    """The bits of v with two zero bits after each."""
    out = 0
    for b in range(MORTON_BITS):
        out |= ((v >> b) & 1) << (3 * b)
    return out


def morton_sorted(rows):
    """The rows in Morton order of their positions in the bounding cube (ties in file order)."""
    xyz = [[float(r[k]) for k in "xyz"] for r in rows]
    lo = [min(p[a] for p in xyz) for a in range(3)]
    span = max(max(p[a] for p in xyz) - lo[a] for a in range(3)) or 1.0
    top = (1 << MORTON_BITS) - 1

    def key(p):
        q = [min(top, int((p[a] - lo[a]) / span * (top + 1))) for a in range(3)]
        return spread(q[0]) | spread(q[1]) << 1 | spread(q[2]) << 2

    return [rows[i] for i in sorted(range(len(rows)), key=lambda i: key(xyz[i]))]


def sort_file(src, out):
    """A particle file's rows in Morton order, ids renumbered, everything else as it was."""
    opener = gzip.open if str(src).endswith(".gz") else open
    with opener(src, "rt") as f:
        reader = csv.DictReader(f)
        fields, rows = reader.fieldnames, list(reader)
    with gzip.open(out, "wt", compresslevel=9) as f:
        f.write(",".join(fields) + "\n")
        for i, r in enumerate(morton_sorted(rows)):
            r["id"] = str(i)
            f.write(",".join(r[k] for k in fields) + "\n")


def at_rest(snapshot, out):
    """A snapshot CSV written as a resting particle file (see the module docstring)."""
    rows = morton_sorted(list(csv.DictReader(open(snapshot))))
    m = [float(r["mass"]) for r in rows]
    com = [sum(mi * float(r[k]) for mi, r in zip(m, rows)) / sum(m) for k in "xyz"]
    with gzip.open(out, "wt", compresslevel=9) as f:
        f.write("id,species,radius,mass,x,y,z,vx,vy,vz,wx,wy,wz\n")
        for i, r in enumerate(rows):
            p = ",".join(f"{float(r[k]) - c:.4f}" for k, c in zip("xyz", com))
            f.write(f"{i},{r['species']},{r['radius']},{r['mass']},{p},0,0,0,0,0,0\n")


def run(exe, scene, out):
    subprocess.run([exe, "run", "--engine", "cpu", "--force", "--out", out, scene], check=True)
    return sorted(pathlib.Path(out, "snapshots").glob("*.csv"))[-1]


def main(exe, work):
    work = pathlib.Path(work)
    work.mkdir(parents=True, exist_ok=True)
    pile = work / "collapsed.csv.gz"
    at_rest(run(exe, str(HERE / "formation_bidisperse_fast.json"), str(work / "collapse")), pile)
    scene = json.loads((HERE / "shake_bidisperse.json").read_text())
    scene["gravity"]["tolerance"] = 1e-2  # the quench only needs a cheap tree
    k = 0
    for steps, count in QUENCHES:
        for _ in range(count):
            k += 1
            scene.update(
                name=f"quench{k:02}",
                particles={"file": str(pile)},
                protocol=[{"settle": {"steps": steps}}],
                output={"sample_every": steps, "snapshot_every": steps, "checkpoint_every": 10**6},
            )
            path = work / "quench.json"
            path.write_text(json.dumps(scene))
            pile = work / f"quench{k:02}.csv.gz"
            at_rest(run(exe, str(path), str(work / "quench")), pile)
            print(f"quench {k}: {steps} steps -> {pile}", flush=True)
    print(f"the pile: {pile} (copy it to {HERE / 'pile_bidisperse.csv.gz'})", flush=True)
    for k, (tolerance, steps) in enumerate(RELAXES, 1):
        scene["gravity"]["tolerance"] = tolerance
        scene.update(
            name=f"relax{k}",
            particles={"file": str(pile)},
            protocol=[{"relax": {"steps": steps, "check_every": 10}}],
            output={"sample_every": 100, "snapshot_every": steps, "checkpoint_every": 2000},
        )
        path = work / "relax.json"
        path.write_text(json.dumps(scene))
        pile = work / f"relax{k}.csv.gz"
        at_rest(run(exe, str(path), str(work / f"relax{k}")), pile)
        print(f"relax {k}: {steps} steps at tolerance {tolerance:g} -> {pile}", flush=True)
    print(f"the relaxed pile: {pile} (copy it to {HERE / 'pile_bidisperse_relaxed.csv.gz'})")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--sort":
        sort_file(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 3:
        main(sys.argv[1], sys.argv[2])
    else:
        sys.exit(__doc__)
