#!/usr/bin/env bash
# LAMMPS on the contact path of the P16 aggregate, for a side-by-side check of
# `rubblepile bench`'s "contact floor" row on the same machine: the 1000 spheres of
# configs/perera2016/aggregate.csv with gravity off (they relax apart, so contacts end within a
# few hundred steps), pair gran/hooke/history with the aggregate's k_n, k_t, damping and mu_s,
# Verlet skin 4 m checked every step (as rubblepile's lists), 4000 steps of dt = 0.08523 s on one
# core. Prints the median microseconds per step of RUNS runs (default 3).
#   apt-get install -y lammps   # Debian's package provides `lmp`
#   benches/lammps_contacts.sh [steps]
set -euo pipefail
steps=${1:-4000}
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
command -v lmp >/dev/null || { echo "lmp not found: apt-get install -y lammps" >&2; exit 1; }

# The data file: type 1 small (40 m), type 2 large (80 m), density 3000 kg/m^3, with the
# aggregate's velocities (spins are zero in the file).
python3 - "$here/../configs/perera2016/aggregate.csv" "$work/aggregate.data" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
lo = min(min(float(r[a]) for r in rows) for a in "xyz") - 200.0
hi = max(max(float(r[a]) for r in rows) for a in "xyz") + 200.0
with open(sys.argv[2], "w") as f:
    f.write(f"P16 aggregate\n\n{len(rows)} atoms\n2 atom types\n\n")
    for a in "xyz":
        f.write(f"{lo} {hi} {a}lo {a}hi\n")
    f.write("\nAtoms # sphere\n\n")
    for k, r in enumerate(rows, 1):
        t = 1 if r["species"] == "small" else 2
        f.write(f"{k} {t} {2 * float(r['radius'])} 3000.0 {r['x']} {r['y']} {r['z']}\n")
    f.write("\nVelocities\n\n")
    for k, r in enumerate(rows, 1):
        f.write(f"{k} {r['vx']} {r['vy']} {r['vz']} {r['wx']} {r['wy']} {r['wz']}\n")
PY

# gamma_n, gamma_t: C_n / mu and C_t / mu of the small-small pair (rubblepile params).
cat > "$work/in.contacts" <<IN
units si
atom_style sphere
boundary m m m
newton off
comm_modify vel yes
read_data $work/aggregate.data
neighbor 4.0 bin
neigh_modify delay 0 every 1 check yes
pair_style gran/hooke/history 4.856e9 1.3874e9 3.169 0.8004 0.7 1
pair_coeff * *
fix 1 all nve/sphere
timestep 0.08523
thermo $steps
run $steps
IN

runs=()
for _ in $(seq "${RUNS:-3}"); do
  t=$(OMP_NUM_THREADS=1 lmp -in "$work/in.contacts" -log none -screen none -echo none -log "$work/log" >/dev/null 2>&1 \
      && grep -m1 "^Loop time" "$work/log" | awk '{print $4}')
  runs+=("$t")
done
python3 - "$steps" "${runs[@]}" <<'PY'
import statistics, sys
steps = int(sys.argv[1]); t = [float(x) for x in sys.argv[2:]]
print(f"LAMMPS gran/hooke/history, P16 aggregate, gravity off, {steps} steps, 1 core: "
      f"{1e6 * statistics.median(t) / steps:.1f} us/step (median of {len(t)}; runs {', '.join(f'{x:.3f}' for x in t)} s)")
PY
