#!/usr/bin/env python3
"""Write run01.json ... run12.json and campaign.json of Perera et al. 2016 (docs/MODEL.md sec. 9).

The shake amplitudes are the paper's ladder of fractions of the escape speed of the aggregate
actually formed (aggregate.csv); the escape speed comes from `rubblepile params`, so there is one
definition of it (sqrt(2 G M / R) at the outer radius R = max(r + s) about the centre of mass).
Usage: python3 configs/perera2016/make_runs.py [path/to/rubblepile]
"""
import json, os, re, subprocess, sys, tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
BIN = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "target", "release", "rubblepile")
# P16 Table 1: percent of escape speed; runs 1-6 frictionless, 7-12 mu_s = 0.7, mu_r = 0.1.
LADDER = [0.92, 9.24, 23.10, 27.73, 36.97, 46.21]

base = json.load(open(os.path.join(HERE, "formation.json")))
base.pop("protocol")
base["particles"] = {"file": "aggregate.csv"}
for s in base["species"]:
    s.pop("count", None)

with tempfile.NamedTemporaryFile("w", suffix=".json", dir=HERE, delete=False) as f:
    probe = dict(base, name="probe")
    json.dump(probe, f)
try:
    out = subprocess.run([BIN, "params", f.name], capture_output=True, text=True, check=True).stdout
finally:
    os.unlink(f.name)
v_esc = float(re.search(r"escape speed ([0-9.eE+-]+) m/s at the outer radius", out).group(1))
print(f"escape speed of aggregate.csv: {v_esc:.4f} m/s")

names = []
for k in range(12):
    friction = k >= 6
    pct = LADDER[k % 6]
    run = json.loads(json.dumps(base))
    run["name"] = f"run{k + 1:02d}"
    run["contact"]["mu_s"] = 0.7 if friction else 0.0
    run["contact"]["mu_r"] = 0.1 if friction else 0.0
    # 16 GPU threads per body (12 x 1000 threads fill little of a big GPU); the CPU sums the same
    # chunks, round-off-level change only (README, gravity.split).
    run["gravity"]["split"] = 16
    # Gravity within 1e-3 of the rms acceleration, the force error of P16's own tree code; judged
    # against shake-seed replicas of the exact sum (docs/RESULTS.md, "Gravity within a tolerance").
    run["gravity"]["tolerance"] = 1e-3
    run["protocol"] = [{"shake": {"v_max": round(pct / 100.0 * v_esc, 6), "cycles": 516, "settle_steps": 200000, "seed": k + 1}}]
    run["output"] = {"sample_every": 20000, "snapshot_every": 2000000, "checkpoint_every": 1000000}
    path = os.path.join(HERE, f"{run['name']}.json")
    with open(path, "w") as f:
        json.dump(run, f, indent=2)
        f.write("\n")
    names.append(os.path.basename(path))
    print(f"{run['name']}: v_max = {run['protocol'][0]['shake']['v_max']} m/s ({pct}% of v_esc), friction {friction}")
with open(os.path.join(HERE, "campaign.json"), "w") as f:
    json.dump({"name": "perera2016", "scenes": names, "replicas": 1}, f, indent=2)
    f.write("\n")
