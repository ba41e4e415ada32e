#!/usr/bin/env python3
"""Form the shipped 10^5-particle pile (pile_bidisperse.csv.gz) again, from nothing.

1. Collapse: formation_bidisperse_fast.json (G x 10, a 4650 m ball) for 8000 steps.
2. Relax at the true G by quenching: short settles of shake_bidisperse.json's scene, each from the
   last one's end with every velocity set to zero (16 of 60 steps, then 10 of 200), which lets the
   pile shed the collapse's compression without bouncing.
Each stage's end is written centred on the centre of mass, at rest, positions to 0.1 mm, gzipped.
About 1.5 h on 2 cores (CPU engine). Usage: configs/large/make_pile.py RUBBLEPILE WORK_DIR
"""
import csv, gzip, json, pathlib, subprocess, sys

HERE = pathlib.Path(__file__).resolve().parent
QUENCHES = [(60, 16), (200, 10)]  # (steps per settle, how many settles)


def at_rest(snapshot, out):
    """A snapshot CSV written as a resting particle file (see the module docstring)."""
    rows = list(csv.DictReader(open(snapshot)))
    m = [float(r["mass"]) for r in rows]
    com = [sum(mi * float(r[k]) for mi, r in zip(m, rows)) / sum(m) for k in "xyz"]
    with gzip.open(out, "wt", compresslevel=9) as f:
        f.write("id,species,radius,mass,x,y,z,vx,vy,vz,wx,wy,wz\n")
        for i, r in enumerate(rows):
            p = ",".join(f"{float(r[k]) - c:.4f}" for k, c in zip("xyz", com))
            f.write(f"{i},{r['species']},{r['radius']},{r['mass']},{p},0,0,0,0,0,0\n")


def run(exe, scene, out):
    subprocess.run([exe, "run", "--engine", "cpu", "--quiet", "--force", "--out", out, scene], check=True)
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
    print(f"the pile: {pile} (copy it to {HERE / 'pile_bidisperse.csv.gz'})")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
