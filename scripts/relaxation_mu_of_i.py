"""How fast a mu(I) incline relaxes to its steady Bagnold flow (E10), measured beside E11
(docs/model.md), against the slope theta, the layer count N and the step dt.

    python scripts/relaxation_mu_of_i.py [--quick]

Each run starts from rest on the glass-bead incline (mu_s = tan 20.9 deg, mu_2 = tan
32.76 deg, i_0 = 0.279, d = 1 mm) and lasts 25 relaxation times; the measured time is the
fits' (dvf.study.verdicts.relaxation_times: the e-folding time of the largest deviation from
E10 once it is below 1e-2 of the surface velocity). E11 gives it exactly for the
discrete model linearised about E10, for implicit Euler steps of dt and as dt -> 0, and
in closed form for many layers. The last table shows first-order convergence in dt:
the measured time minus E11's limit halves with dt (about dt / 2).
"""

import argparse
import math

import numpy as np

import dvf
from dvf.solvers import stepping
from dvf.study import theory, verdicts

MU_S, MU_2, I_0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279


def scene(theta, layers, dt):
    table = {"layers": layers, "width": 1e-3, "density": 1500.0, "pressure": 0.0,
             "mu_s": MU_S, "tilt": 90.0 - theta, "plate_a": "smooth", "plate_b": "rough",
             "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0},
             "profile": {"kind": "values", "values": [0.0] * layers}}
    rate = theory.relaxation_rate(dvf.Scene.from_dict(dict(table, run={"t_end": 1.0})))
    t_end = 25.0 / rate
    table["run"] = {"t_end": t_end, "samples": 201, "dt": dt}
    return dvf.Scene.from_dict(table), rate


def measure(theta, layers, dt):
    sc, rate = scene(theta, layers, dt)
    res = stepping.solve(sc, sc.initial_velocities(1))
    expect = theory.steady_incline(sc)
    tau = verdicts.relaxation_times(np.asarray(sc.times), res.velocity, expect)[0]
    return tau, 1.0 / rate, theory.relaxation_time_implicit(rate, dt), \
        theory.relaxation_continuum(sc)


def row(label, tau, limit, at_dt, continuum):
    print(f"{label:>14s} {tau:12.5g} {at_dt:12.5g} {tau / at_dt - 1:+11.2e} {limit:12.5g} "
          f"{continuum:12.5g}")


def header(first):
    print(f"{first:>14s} {'measured':>12s} {'E11 at dt':>12s} {'rel. diff':>11s} "
          f"{'E11 dt->0':>12s} {'continuum':>12s}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer slopes, sizes and steps")
    args = ap.parse_args()
    print("relaxation time (s) against the slope, N = 40, dt = 0.01 s")
    header("theta (deg)")
    for theta in (21.5, 25.0) if args.quick else (21.5, 23.0, 25.0, 28.0, 30.0):
        row(f"{theta:g}", *measure(theta, 40, 1e-2))
    print("\nagainst N, theta = 25 deg, dt = 0.01 s (E11 tends to N^(3/2) x const)")
    header("N")
    for n in (10, 40) if args.quick else (10, 20, 40, 80, 160):
        tau, limit, at_dt, cont = measure(25.0, n, 1e-2)
        row(f"{n}", tau, limit, at_dt, cont)
    print("\nagainst dt, theta = 25 deg, N = 40: measured - E11 (dt -> 0), and its ratio to "
          "the next smaller dt (2 = first order)")
    print(f"{'dt (s)':>14s} {'measured':>12s} {'- E11 dt->0':>12s} {'ratio':>8s}")
    steps = (0.04, 0.02, 0.01) if args.quick else (0.08, 0.04, 0.02, 0.01, 0.005)
    diffs = []
    for dt in steps:
        tau, limit, _, _ = measure(25.0, 40, dt)
        diffs.append((dt, tau, tau - limit))
    for k, (dt, tau, diff) in enumerate(diffs):
        ratio = f"{diff / diffs[k + 1][2]:8.3f}" if k + 1 < len(diffs) else ""
        print(f"{dt:14g} {tau:12.6g} {diff:12.4e} {ratio}")


if __name__ == "__main__":
    main()
