"""How right the progress bar's ETA is: for runs of each solver, the remaining time that
the bar's fraction predicts (elapsed x (1 - f) / f, which is what click's bar shows) at
10%, 25% and 50% of the bar, over the remaining time that followed.

    python scripts/progress_eta.py            # about a minute on 2 cores
    python scripts/progress_eta.py --quick    # smaller runs

A ratio of 1 is a perfect ETA; above 1 the bar promises more time than it takes.
The aim is within a factor of two from 10% of the work on. Figures vary with the
machine's load: compare ratios, not seconds.
"""

import argparse
import time

import dvf
from dvf.solvers import SOLVERS

CHANNEL = {"width": 1e-3, "density": 1.0, "pressure": 1.0, "mu_d": 0.3, "mu_s": 0.5}


def scenes(scale):
    return [
        ("event, white noise, log-spaced output (merge-only)", dict(
            CHANNEL, layers=int(1_000_000 * scale), profile={"kind": "white", "mean": 3.0},
            run={"t_end": 100.0, "samples": 61, "spacing": "log"}), 1),
        ("event, incline, random walk (splits), 4 members", dict(
            CHANNEL, layers=int(200_000 * scale), tilt=10.0,
            profile={"kind": "random_walk", "mean": 0.0, "amplitude": 0.01},
            run={"t_end": 1.0, "samples": 11}), 4),
        ("stepping, white noise", dict(
            CHANNEL, layers=int(20_000 * scale), profile={"kind": "white", "mean": 3.0},
            run={"t_end": 1.0, "samples": 11, "solver": "stepping", "dt": 1e-4}), 1),
        ("regularized LSODA, white noise, 3 members", dict(
            CHANNEL, layers=int(400 * scale), profile={"kind": "white", "mean": 3.0},
            run={"t_end": 0.5, "samples": 11, "solver": "regularized", "eps": 1e-3,
                 "method": "LSODA"}), 3),
    ]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="runs a quarter the size")
    args = ap.parse_args()
    # compile the kernels first, so that no run pays it
    for _, table, _ in scenes(0.001 if not args.quick else 0.00025):
        sc = dvf.Scene.from_dict(dict(table, layers=max(table["layers"], 20)))
        SOLVERS[sc.solver].solve(sc, sc.initial_velocities(1), velocity=False)
    print(f"{'run':52s} {'wall (s)':>8s}  ETA / actual remaining at 10%, 25%, 50% of the bar")
    for name, table, members in scenes(0.25 if args.quick else 1.0):
        sc = dvf.Scene.from_dict(table)
        v0 = sc.initial_velocities(members)
        calls = []
        t0 = time.perf_counter()
        SOLVERS[sc.solver].solve(sc, v0, velocity=False, progress=lambda d, tot, share, w:
                                 calls.append((time.perf_counter() - t0, (d + share) / tot)))
        wall = time.perf_counter() - t0
        ratios = []
        for mark in (0.10, 0.25, 0.50):
            at = next(((t, f) for t, f in calls if f >= mark), None)
            if at is None or at[1] >= 1.0:
                ratios.append("-")
                continue
            t, f = at
            ratios.append(f"{t * (1 - f) / f / max(wall - t, 1e-9):.2f}")
        print(f"{name:52s} {wall:8.2f}  {'  '.join(ratios)}")


if __name__ == "__main__":
    main()
