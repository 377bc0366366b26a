"""How often a mu(I) step does not solve at once, and whether a run ever fails: random
scenes over three ranges of the slip law, each run with the stepping solver.

    python scripts/mu_of_i_robustness.py [--scenes K] [--seed S]

Each scene has 1 to 80 layers, a density of 1 to 10^4 kg m-3, a width of 0.1 to 100
mm, mu_s of 0.1 to 0.7 and a white-noise start, and is a channel between rough plates
(a pressure of 1 to 1000 Pa) or an incline with a free surface (no pressure), tilted
at 0 to 90 degrees; dt is 10 us to 30 ms (log-uniform), and each runs 0.2 s. The
table gives, for each range of i_0 and mu_2 - mu_s, the scenes, those whose run failed
(a step that no start and no substeps solved), and the steps that needed a retry (the
constant-friction start or substeps: ``solve_retries``) among all steps. The steps'
own conditions are checked in the test suite (tests/solvers/test_mu_of_i.py), not here.
K scenes a range (default 300): about a minute on 2 cores.
"""

import argparse
import math
import time

import numpy as np

import dvf
from dvf.solvers import SOLVERS

#: (i_0 range, mu_2 - mu_s range), each drawn log-uniform
RANGES = [((0.1, 10.0), (0.01, 0.8)), ((10.0, 1e4), (0.01, 0.8)), ((0.1, 1e4), (1e-6, 0.01))]


def log_uniform(rng, lo, hi):
    return float(10 ** rng.uniform(math.log10(lo), math.log10(hi)))


def scene(rng, i0_range, gap_range):
    mu_s = float(rng.uniform(0.1, 0.7))
    channel = bool(rng.integers(2))
    return {
        "layers": int(rng.integers(1, 81)), "width": log_uniform(rng, 1e-4, 0.1),
        "density": log_uniform(rng, 1.0, 1e4),
        "pressure": log_uniform(rng, 1.0, 1000.0) if channel else 0.0, "mu_s": mu_s,
        "friction": {"law": "mu_of_i", "mu_2": mu_s + log_uniform(rng, *gap_range),
                     "i_0": log_uniform(rng, *i0_range)},
        "profile": {"kind": "white", "mean": float(rng.uniform(0.1, 3.0)),
                    "amplitude": float(rng.uniform(0.01, 0.5)),
                    "seed": int(rng.integers(1 << 30))},
        "plate_a": "rough" if channel else "smooth", "plate_b": "rough",
        "tilt": float(rng.uniform(0.0, 90.0)),
        "run": {"t_end": 0.2, "samples": 3, "dt": log_uniform(rng, 1e-5, 3e-2)}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=300, help="scenes a range")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    solver = SOLVERS["stepping"]
    print(f"{'i_0':>14s} {'mu_2 - mu_s':>14s} {'scenes':>7s} {'failed':>7s} "
          f"{'steps that needed a retry':>28s} {'s':>6s}")
    for i0_range, gap_range in RANGES:
        t0 = time.perf_counter()
        failed = retried = steps = used = 0
        while used < args.scenes:
            table = scene(rng, i0_range, gap_range)
            try:
                sc = dvf.Scene.from_dict(table)
            except dvf.InputError:  # outside what a scene accepts (i_0 past its bound)
                continue
            used += 1
            steps += math.ceil(sc.t_end / table["run"]["dt"])
            try:
                res = solver.solve(sc, sc.initial_velocities(1), velocity=False)
            except dvf.RunError:
                failed += 1
                continue
            retried += int(res.extras["solve_retries"][0])
        print(f"{f'{i0_range[0]:g} to {i0_range[1]:g}':>14s} "
              f"{f'{gap_range[0]:g} to {gap_range[1]:g}':>14s} {used:7d} {failed:7d} "
              f"{f'{retried} in {steps}':>28s} {time.perf_counter() - t0:6.0f}")


if __name__ == "__main__":
    main()
