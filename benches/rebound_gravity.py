#!/usr/bin/env python3
"""REBOUND's direct-sum gravity-only leapfrog step at N = 1000 (gravity="basic"), the comparison
point for the CPU engine's direct sum. Run beside `rubblepile bench` on the same machine: pip install rebound, then
python3 benches/rebound_gravity.py. Prints the median ms per step of 5 repeats of 50 steps."""
import random, statistics, time
import rebound

def scene(n=1000, side=4000.0, seed=5):
    random.seed(seed)
    sim = rebound.Simulation()
    sim.G = 6.674e-11
    sim.gravity = "basic"
    sim.integrator = "leapfrog"
    sim.dt = 0.08523
    for i in range(n):
        r = 40.0 if i < n // 2 else 80.0
        m = 4.0 / 3.0 * 3.141592653589793 * r**3 * 3000.0
        sim.add(m=m, x=random.uniform(-side / 2, side / 2), y=random.uniform(-side / 2, side / 2), z=random.uniform(-side / 2, side / 2))
    return sim

sim = scene()
sim.steps(5)
times = []
for _ in range(5):
    t0 = time.perf_counter()
    sim.steps(50)
    times.append((time.perf_counter() - t0) / 50)
print(f"REBOUND {rebound.__version__} gravity='basic' leapfrog, N = 1000: {1e3 * statistics.median(times):.3f} ms/step (median of 5 x 50 steps)")
