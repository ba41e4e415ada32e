#!/usr/bin/env python3
"""The spin at which the spun P16 aggregate should fail, with and without cohesion, against the
onset measured in a run's series.

Balance across the plane through the spin axis: the centrifugal pull on one half of a uniform
sphere (rho w^2 pi R^4 / 4) against the gravity between the halves (3 G M^2 / (16 R^2)) and the
bulk tensile strength sigma across the plane (sigma pi R^2):

    w^2 = G M / R^3 + 4 sigma / (rho R^2),

whose first term is also the equator's shedding spin. sigma is Rumpf's (1958) tensile strength
of a bonded packing, phi / pi times the bond force a particle carries in sum over its mean d^2:
sigma = (phi / pi) (2 sum_contacts F_c / N) / <d^2>, F_c = cohesion pi (beta r*)^2 per contact
(docs/MODEL.md sec. 5c). The onset is the first sample with c/a < 0.95.
    python3 configs/spinup/force_balance.py SCENE.json [SERIES.csv]
"""
import csv, json, math, os, sys

G = 6.674e-11
scene_path = sys.argv[1]
cfg = json.load(open(scene_path))
here = os.path.dirname(os.path.abspath(scene_path))
rows = list(csv.DictReader(open(os.path.join(here, cfg["particles"]["file"]))))
pos = [(float(r["x"]), float(r["y"]), float(r["z"])) for r in rows]
rad = [float(r["radius"]) for r in rows]
mass = [float(r["mass"]) for r in rows]
n, m_tot = len(rows), sum(mass)
com = [sum(m * p[k] for m, p in zip(mass, pos)) / m_tot for k in range(3)]
outer = max(math.dist(p, com) + s for p, s in zip(pos, rad))
rho = m_tot / (4.0 / 3.0 * math.pi * outer ** 3)
phi = sum(4.0 / 3.0 * math.pi * s ** 3 for s in rad) / (4.0 / 3.0 * math.pi * outer ** 3)
cohesion = cfg["contact"].get("cohesion", 0.0)
beta = cfg["contact"].get("beta", 0.5)
bond_sum, contacts = 0.0, 0
for i in range(n):
    for j in range(i + 1, n):
        if math.dist(pos[i], pos[j]) < rad[i] + rad[j]:
            contacts += 1
            r_star = rad[i] * rad[j] / (rad[i] + rad[j])
            bond_sum += cohesion * math.pi * (beta * r_star) ** 2
d2 = sum((2 * s) ** 2 for s in rad) / n
sigma = phi / math.pi * (2 * bond_sum / n) / d2
w2 = G * m_tot / outer ** 3 + 4 * sigma / (rho * outer ** 2)
period = 2 * math.pi / math.sqrt(w2) / 3600
print(f"{cfg['name']}: cohesion {cohesion} Pa, {contacts} contacts, phi {phi:.3f}, R {outer:.1f} m, "
      f"rho {rho:.0f} kg/m^3, bulk tensile strength {sigma:.1f} Pa: predicted failure at {period:.3f} h")
if len(sys.argv) > 2:
    series = list(csv.DictReader(open(sys.argv[2])))
    onset = next((r for r in series if int(r["step"]) > 0 and float(r["axis_c_over_a"]) < 0.95), None)
    if onset:
        p = float(onset["spin_period"]) / 3600
        print(f"  measured onset (c/a < 0.95) at step {onset['step']}: {p:.3f} h, "
              f"{p / period:.3f} of the prediction")
