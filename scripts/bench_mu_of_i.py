"""Cost of the mu(I) implicit step against N: ns per layer and step, and Newton iterations
per step, for N = 10^3 .. 10^6 (or --quick: to 10^5).

    python scripts/bench_mu_of_i.py [--quick] [--steps K]

Two scenes, each run for the same K steps (default 50) of dt = 1 ms at every N, so that
every N sees the same stretch of the same dynamics: a glass-bead incline at 25 degrees
from rest (everything slides) and a white-noise channel between rough plates (plugs
form, stick and break). After its first iteration a step iterates only on blocks around
the interfaces still unsolved, so ns per layer-step should stay flat in N while the
iterations per step, set by the hardest region, grow slowly. Small N are repeated to
fill about a second and the fastest repeat is shown. Figures vary with the machine's
load: compare within one run.
"""

import argparse
import math
import time

import dvf
from dvf.solvers import stepping

MU_S, MU_2, I_0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279


def scenes(n, steps):
    dt = 1e-3
    run = {"t_end": steps * dt, "samples": 2, "dt": dt}
    yield "incline 25 deg", {
        "layers": n, "width": 1e-3, "density": 1500.0, "pressure": 0.0, "mu_s": MU_S,
        "tilt": 65.0, "plate_a": "smooth", "plate_b": "rough",
        "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0},
        "profile": {"kind": "values", "values": [0.0] * n}, "run": run}
    yield "white-noise channel", {
        "layers": n, "width": 1e-3, "density": 1500.0, "pressure": 100.0, "mu_s": 0.5,
        "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
        "profile": {"kind": "white", "mean": 1.0, "amplitude": 0.1, "seed": 1}, "run": run}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 10^5")
    ap.add_argument("--steps", type=int, default=50, help="steps of 1 ms at every N")
    args = ap.parse_args()
    for _, table in scenes(100, 10):  # compile first
        sc = dvf.Scene.from_dict(table)
        stepping.solve(sc, sc.initial_velocities(1), velocity=False)
    sizes = (1_000, 10_000, 100_000) if args.quick else (1_000, 10_000, 100_000, 1_000_000)
    print(f"{'scene':22s} {'N':>9s} {'steps':>6s} {'ns/layer-step':>14s} {'iterations/step':>16s} "
          f"{'most in a step':>15s}")
    for n in sizes:
        for name, table in scenes(n, args.steps):
            sc = dvf.Scene.from_dict(table)
            v0 = sc.initial_velocities(1)
            sec, spent = math.inf, 0.0
            while spent < 1.0:
                t0 = time.perf_counter()
                res = stepping.solve(sc, v0, velocity=False)
                once = time.perf_counter() - t0
                sec, spent = min(sec, once), spent + once
            done = int(res.work_count[0])
            print(f"{name:22s} {n:9d} {done:6d} {1e9 * sec / (n * done):14.1f} "
                  f"{res.solve_iterations[0] / done:16.2f} {int(res.solve_iterations_max[0]):15d}")


if __name__ == "__main__":
    main()
