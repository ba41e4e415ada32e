#!/usr/bin/env python3
"""rubblepile's CPU engine beside LAMMPS and REBOUND on this machine, interleaved.

Each round runs, one after the other: LAMMPS on the contact floor (benches/lammps_contacts.sh, one
run), `rubblepile bench --per-core --quick` (contact floor, direct sum and full P16 step, on one
thread and on all), and REBOUND's gravity-only step (benches/rebound_gravity.py). Interleaving
keeps a drift in the machine's speed from landing on one side only. Prints each figure's median
over the rounds and the ratios, per step in wall time and in CPU time.
    apt-get install -y lammps; pip install rebound; cargo build --release
    python3 benches/side_by_side.py [rounds]          (RUBBLEPILE=path/to/binary to override)
"""
import json, os, re, statistics, subprocess, sys, tempfile

here = os.path.dirname(os.path.abspath(__file__))
binary = os.environ.get("RUBBLEPILE", os.path.join(here, "..", "target", "release", "rubblepile"))
rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3

def lammps_us():
    out = subprocess.run([os.path.join(here, "lammps_contacts.sh")], env={**os.environ, "RUNS": "1"},
                         capture_output=True, text=True, check=True).stdout
    return float(re.search(r"([0-9.]+) us/step", out).group(1))

def rebound_ms():
    out = subprocess.run([sys.executable, os.path.join(here, "rebound_gravity.py")],
                         capture_output=True, text=True, check=True).stdout
    m = re.search(r"([0-9.]+) ms/step wall, ([0-9.]+) ms/step CPU", out)
    return float(m.group(1)), float(m.group(2))

def rubblepile_rows():
    with tempfile.NamedTemporaryFile(suffix=".json") as f:
        subprocess.run([binary, "bench", "--per-core", "--quick", "--json", f.name],
                       capture_output=True, text=True, check=True)
        return json.load(open(f.name))

seen = {}
def note(key, value):
    seen.setdefault(key, []).append(value)

for r in range(rounds):
    note("LAMMPS contact floor, 1 core: us/step", lammps_us())
    for row in rubblepile_rows():
        case = row["case"].split(":")[0]
        note(f"rubblepile {case}, {row['threads']} thread(s): us/step wall", 1e6 * row["wall_seconds_per_step"])
        note(f"rubblepile {case}, {row['threads']} thread(s): us/step CPU", 1e6 * row["cpu_seconds_per_step"])
    wall, cpu = rebound_ms()
    note("REBOUND gravity-only step, 1 core: us/step wall", 1e3 * wall)
    note("REBOUND gravity-only step, 1 core: us/step CPU", 1e3 * cpu)
    print(f"round {r + 1} of {rounds} done", file=sys.stderr)

med = {k: statistics.median(v) for k, v in seen.items()}
print(f"Medians over {rounds} interleaved rounds:\n")
for k, v in med.items():
    print(f"  {k:<66} {v:10.1f}   (rounds: {', '.join(f'{x:.1f}' for x in seen[k])})")
lammps = med["LAMMPS contact floor, 1 core: us/step"]
rebound = med["REBOUND gravity-only step, 1 core: us/step CPU"]
print("\nRatios (rubblepile / peer; below 1 rubblepile is faster):\n")
for k, v in med.items():
    if k.startswith("rubblepile contact floor"):
        print(f"  {k:<66} / LAMMPS  {v / lammps:5.2f}")
    if k.startswith("rubblepile direct sum") or k.startswith("rubblepile full P16 step"):
        print(f"  {k:<66} / REBOUND {v / rebound:5.2f}")
