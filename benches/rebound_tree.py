#!/usr/bin/env python3
"""REBOUND's tree gravity beside `rubblepile bench`'s tree table.

The bench's cloud law: N P16 spheres (half 40 m, half 80 m, 3000 kg/m^3) uniform in a ball of
radius 1000 m * N^(1/3), G = 6.674e-11. For each opening angle, REBOUND's tree
(gravity="tree", opening_angle2 = theta^2, one thread) and its plain sum (gravity="basic") are
evaluated at the same positions; the error of each particle's acceleration is taken over the rms
acceleration, as rubblepile's table does. Prints rms and max error and the median milliseconds of
a tree evaluation (a leapfrog step, one force evaluation) over 3 repeats.
    pip install rebound
    python3 benches/rebound_tree.py [N ...]        (default 10000 100000)
"""
import math, random, statistics, sys, time
import rebound

G = 6.674e-11


def cloud(n, seed=11):
    rng = random.Random(seed)
    radius = 1000.0 * n ** (1.0 / 3.0)
    out = []
    while len(out) < n:
        p = [rng.uniform(-1.0, 1.0) for _ in range(3)]
        if p[0] ** 2 + p[1] ** 2 + p[2] ** 2 <= 1.0:
            s = 40.0 if len(out) < n // 2 else 80.0
            out.append((4.0 / 3.0 * math.pi * s ** 3 * 3000.0, s, [radius * c for c in p]))
    return out, radius


def simulation(bodies, box, gravity, theta=0.5):
    sim = rebound.Simulation()
    sim.G = G
    sim.integrator = "leapfrog"
    sim.gravity = gravity
    if gravity == "tree":
        # One root box of side `box` (REBOUND 5.2's Python module sets its fields directly).
        sim.root_size = box
        sim.N_root_x = sim.N_root_y = sim.N_root_z = 1
        sim.opening_angle2 = theta * theta
    # A step this short leaves the positions where they are to the last bit that matters.
    sim.dt = 1e-30
    for m, s, (x, y, z) in bodies:
        sim.add(m=m, r=s, x=x, y=y, z=z)
    return sim


def accelerations(sim):
    sim.steps(1)
    return [(p.ax, p.ay, p.az) for p in sim.particles]


for n in [int(a) for a in sys.argv[1:]] or [10000, 100000]:
    bodies, radius = cloud(n)
    box = 4.0 * radius
    exact = accelerations(simulation(bodies, box, "basic"))
    a_rms = math.sqrt(sum(a[0] ** 2 + a[1] ** 2 + a[2] ** 2 for a in exact) / n)
    for theta in (0.3, 0.5, 0.7):
        sim = simulation(bodies, box, "tree", theta)
        tree = accelerations(sim)
        errors = [math.dist(a, b) / a_rms for a, b in zip(tree, exact)]
        rms = math.sqrt(sum(e * e for e in errors) / n)
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            sim.steps(1)
            times.append(time.perf_counter() - t0)
        print(f"REBOUND {rebound.__version__} tree N = {n} theta {theta}: rms error {rms:.2e}, "
              f"max {max(errors):.2e}, {1e3 * statistics.median(times):.1f} ms/evaluation (one thread)")
