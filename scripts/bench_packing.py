"""Cost of friction that follows the packing: ns per layer and step of the stepping solver
on the same scene with and without [packing], measured side by side.

    python scripts/bench_packing.py [--quick] [--repeat R]

Scenes: a white-noise channel (plugs form; the stick checks of mu_s > mu_d at work) and
a glass-bead incline at 25 degrees moving as the Bagnold flow (every interface slips
every step: the packing's most work), each with constant friction and with mu(I), at N
= 10^3 .. 10^6 layers (--quick: to 10^5). Each is run R times (default 3), alternating,
and the fastest of each is kept; the velocities are not kept (the packing output
neither), so the figures are the steps' own.

'with' is the same run with a dense [packing] (phi_0 = 0.62 against phi_c = 0.6; with
mu(I) a = 0.05) whose dilatancy is too weak to change the flow (K = 1e-9: coefficients
moved by about 1e-11): the solver does all of the packing's work at every step (the
shift of every coefficient, the strain update of every interface that slips) on the
steps of the flow without packing, so the ratio is the packing's own cost (the aim: at
most 1.3). 'dense' is K = 0.5: another flow, whose steps may take the mu(I) solve more
iterations or the constant-friction step more stick checks; it is shown beside, not
compared.
Figures vary with the machine's load: compare the ratio, not the columns.
"""

import argparse
import math
import time

import dvf
from dvf.solvers import stepping
from dvf.study import theory

MU_S, MU_2, I_0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279
DENSE = {"phi_0": 0.62, "phi_c": 0.6, "dilatancy": 0.5}


def scenes(n, steps):
    dt = 1e-3
    run = {"t_end": steps * dt, "samples": 2, "dt": dt, "solver": "stepping"}
    white = {"kind": "white", "mean": 1.0, "amplitude": 0.1, "seed": 1}
    channel = {"layers": n, "width": 1e-3, "density": 1500.0, "pressure": 100.0,
               "mu_s": 0.5, "profile": white, "run": run}
    yield "white-noise channel", "constant", {**channel, "mu_d": 0.4}, DENSE
    yield "white-noise channel", "mu(I)", {
        **channel, "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3}}, \
        {**DENSE, "a": 0.05}
    incline = {"layers": n, "width": 1e-3, "density": 1500.0, "pressure": 0.0,
               "mu_s": MU_S, "tilt": 65.0, "plate_a": "smooth", "plate_b": "rough",
               "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0}, "run": run}
    _, bagnold = theory.bagnold(dvf.Scene.from_dict(
        {**incline, "profile": {"kind": "values", "values": [0.0] * n}}))
    moving = {"kind": "values", "values": bagnold.tolist()}
    yield "incline 25 deg, Bagnold", "mu(I)", {**incline, "profile": moving}, \
        {**DENSE, "a": 0.05}
    flat = {k: v for k, v in incline.items() if k != "friction"}
    yield "incline 25 deg, Bagnold", "constant", {**flat, "mu_d": MU_S * 0.99,
                                                  "profile": moving}, DENSE


def timed(table):
    sc = dvf.Scene.from_dict(table)
    v0 = sc.initial_velocities(1)
    t0 = time.perf_counter()
    res = stepping.solve(sc, v0, velocity=False)
    return (time.perf_counter() - t0) / int(res.work_count[0]) / sc.layers * 1e9


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 10^5")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    sizes = [10**3, 10**4, 10**5] + ([] if args.quick else [10**6])
    for _, _, table, dense in scenes(100, 5):  # compiled before anything is timed
        timed(table), timed({**table, "packing": dense})
    print("ns per layer and step, the fastest of each; 'ratio': with / without")
    print(f"{'scene':26s} {'law':9s} {'N':>8s} {'without':>8s} {'with':>8s} {'ratio':>6s} "
          f"{'dense':>8s}")
    for n in sizes:
        steps = max(5, min(200, 2 * 10**7 // n))
        for name, law, table, dense in scenes(n, steps):
            plain = packed = other = math.inf
            for _ in range(args.repeat):
                plain = min(plain, timed(table))
                packed = min(packed, timed({**table, "packing": {**dense, "dilatancy": 1e-9}}))
                other = min(other, timed({**table, "packing": dense}))
            print(f"{name:26s} {law:9s} {n:8d} {plain:8.1f} {packed:8.1f} {packed / plain:6.2f} "
                  f"{other:8.1f}", flush=True)


if __name__ == "__main__":
    main()
