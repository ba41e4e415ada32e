#!/usr/bin/env python3
"""REBOUND's direct-sum gravity on the P16 aggregate, beside `rubblepile bench`'s "full P16 step" row.

The 1000 spheres of configs/perera2016/aggregate.csv (masses and positions as rubblepile reads them),
G = 6.674e-11, dt = 0.08523 s, REBOUND's leapfrog with gravity="basic" (the plain O(N^2) sum, one
thread): a gravity-only step, no contacts. Prints the median milliseconds per step and the CPU time
per step of five repeats of 200 steps.
    pip install rebound
    python3 benches/rebound_gravity.py [steps]
"""
import csv, os, statistics, sys, time
import rebound

here = os.path.dirname(os.path.abspath(__file__))
rows = list(csv.DictReader(open(os.path.join(here, "..", "configs", "perera2016", "aggregate.csv"))))
steps = int(sys.argv[1]) if len(sys.argv) > 1 else 200

sim = rebound.Simulation()
sim.G = 6.674e-11
sim.gravity = "basic"
sim.integrator = "leapfrog"
sim.dt = 0.08523
for r in rows:
    sim.add(m=float(r["mass"]), r=float(r["radius"]),
            x=float(r["x"]), y=float(r["y"]), z=float(r["z"]),
            vx=float(r["vx"]), vy=float(r["vy"]), vz=float(r["vz"]))
sim.steps(5)
wall, cpu = [], []
for _ in range(5):
    t0, c0 = time.perf_counter(), time.process_time()
    sim.steps(steps)
    wall.append((time.perf_counter() - t0) / steps)
    cpu.append((time.process_time() - c0) / steps)
print(f"REBOUND {rebound.__version__} gravity='basic' leapfrog, P16 aggregate (N = {sim.N}): "
      f"{1e3 * statistics.median(wall):.3f} ms/step wall, {1e3 * statistics.median(cpu):.3f} ms/step CPU "
      f"(median of 5 x {steps} steps)")
