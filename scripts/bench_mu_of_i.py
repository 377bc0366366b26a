"""Cost of the mu(I) implicit step against N: ns per layer and step, beside the exact
constant-friction step on the same scene, for N = 10^3 .. 10^6 (or --quick: to 10^5).

    python scripts/bench_mu_of_i.py [--quick] [--steps K]

Two scenes, each stepped K times (default 50) with dt = 1 ms at every N, so that every
N sees the same stretch of the same dynamics: a glass-bead incline at 25 degrees from
rest (everything slides) and a white-noise channel between rough plates (plugs form,
stick and break). Each step is timed alone, so the table separates the first step
(from rest or from the noise, where the start is furthest from the solution) and the
first ten from the steps after them. The mu(I) step is the solver's own
(dvf.solvers.stepping._plugs.mui_collapsed: the step solved on its chain of plugs where
they hold); 'whole' times the step without that collapse (_mui.mui_advance), from its
own trajectory, beside it in the same run.
Its work apart from the machine is the 'iterated' column: the interfaces its Newton
iterations worked on, summed over the iterations, per layer and step.

The last columns time the constant-friction step (the exact O(N) prox with mu_d = mu_s)
on the same scene, in the same run, interleaved step by step with the mu(I) step: it
does a fixed amount of work per layer, so its cost per layer shows what the machine's
memory hierarchy alone does to an O(N) pass as N grows. A mu(I) cost that is a constant
multiple of it is linear in N. Each N is run at least twice (small N to fill about a
second) and the fastest repeat of each step is kept, so the work arrays' memory is
warm; 'cold' is the first step of the first run, whose time includes the first touch
of that memory (the operating system mapping and zeroing it, once a process for the
largest stack it runs). 'worst 1-10' is the costliest of the first ten steps over the
mean of steps 10..K (the settled step). Figures vary with the machine's load: compare
within one run.
"""

import argparse
import math
import time

import numpy as np

import dvf
from dvf.solvers.stepping import _mui, _plugs
from dvf.solvers.stepping._tv import tv_prox, tv_work

MU_S, MU_2, I_0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279
DT = 1e-3


def scenes(n):
    yield "incline 25 deg", {
        "layers": n, "width": 1e-3, "density": 1500.0, "pressure": 0.0, "mu_s": MU_S,
        "tilt": 65.0, "plate_a": "smooth", "plate_b": "rough",
        "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0},
        "profile": {"kind": "values", "values": [0.0] * n}}
    yield "white-noise channel", {
        "layers": n, "width": 1e-3, "density": 1500.0, "pressure": 100.0, "mu_s": 0.5,
        "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
        "profile": {"kind": "white", "mean": 1.0, "amplitude": 0.1, "seed": 1}}


def run(table, steps):
    """Per-step seconds of the mu(I) step and of the constant-friction step (each from
    its own trajectory of the scene), and the mu(I) step's Newton iterations and
    interfaces iterated."""
    sc = dvf.Scene.from_dict({**table, "run": {"t_end": steps * DT, "samples": 2, "dt": DT}})
    n = sc.layers
    m = np.ascontiguousarray(sc.mass, dtype=float)
    cs = sc.mu_s * sc.pressure
    c2 = sc.mu_2 * sc.pressure
    us = np.asarray(sc.slip_scale, dtype=float)
    ra, rb = sc.plate_a == "rough", sc.plate_b == "rough"
    lam = DT * cs * np.r_[float(ra), np.ones(n - 1), float(rb)]
    v = sc.initial_velocities(1)[0].copy()
    w = v.copy()
    q = np.zeros(n + 1)
    work = np.empty((_mui.N_WORK, n + 2))
    segs = np.empty((4, n + 2), np.int64)
    tv = tv_work(n)
    y, keep_v, keep_q, lam2 = np.empty(n), np.empty(n), np.empty(n + 1), np.empty(n + 1)
    red = _plugs.plug_work(n, np.zeros(3, np.int64))
    u, qu = v.copy(), q.copy()  # the trajectory of the step without the collapse
    spent = np.zeros(3, np.int64)
    mui, const, whole = np.empty(steps), np.empty(steps), np.empty(steps)
    its, iterated = np.empty(steps, np.int64), np.empty(steps, np.int64)
    system = (m, (cs, c2, us), DT)
    for s in range(steps):
        t0 = time.perf_counter()
        ok = _plugs.mui_collapsed(v, sc.gz, system, (ra, rb), q, y, (work, segs), (lam2, tv),
                                  (keep_v, keep_q), spent, red)
        mui[s] = time.perf_counter() - t0
        its[s], iterated[s] = spent[0], spent[2]
        if not ok:
            raise SystemExit(f"{n} layers: step {s} not solved")
        t0 = time.perf_counter()
        ok = _mui.mui_advance(u, sc.gz, system, (ra, rb), qu, y, (work, segs), (lam2, tv),
                              (keep_v, keep_q), spent)
        whole[s] = time.perf_counter() - t0
        if not ok:
            raise SystemExit(f"{n} layers: step {s} not solved whole")
        t0 = time.perf_counter()
        tv_prox(w + DT * sc.gz, m, lam, w, *tv)
        const[s] = time.perf_counter() - t0
    return mui, const, its, iterated, whole


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 10^5")
    ap.add_argument("--steps", type=int, default=50, help="steps of 1 ms at every N (> 10)")
    args = ap.parse_args()
    if args.steps <= 10:
        ap.error("--steps must be more than 10")
    for _, table in scenes(100):  # compile first
        run(table, 3)
    sizes = (1_000, 10_000, 100_000) if args.quick else (1_000, 10_000, 100_000, 1_000_000)
    print("ns per layer and step: the first step, the mean of steps 2..K, 10..K and all; "
          "'iterated': interfaces\niterated per layer and step (summed over iterations); "
          "'const': the constant-friction step,\nsame scene, same run")
    print(f"{'scene':20s} {'N':>8s} {'first':>6s} {'cold':>5s} {'2..K':>5s} {'10..K':>5s} "
          f"{'worst 1-10':>10s} {'all':>5s} {'iter/step':>9s} {'most':>5s} {'iterated':>8s} "
          f"{'const':>6s} {'all/const':>9s} {'whole':>6s} {'whole/const':>11s}")
    for n in sizes:
        for name, table in scenes(n):
            mui, const, whole, spent, repeats, cold = None, None, None, 0.0, 0, None
            while spent < 1.0 or repeats < 2:  # the fastest repeat of each step
                a, b, its, iterated, c = run(table, args.steps)
                repeats += 1
                cold = a[0] if cold is None else cold
                mui = a if mui is None else np.minimum(mui, a)
                const = b if const is None else np.minimum(const, b)
                whole = c if whole is None else np.minimum(whole, c)
                spent += a.sum() + b.sum() + c.sum()
            per = 1e9 / n
            print(f"{name:20s} {n:8d} {per * mui[0]:6.0f} {per * cold:5.0f} "
                  f"{per * mui[1:].mean():5.0f} {per * mui[9:].mean():5.0f} "
                  f"{mui[:10].max() / mui[9:].mean():10.2f} {per * mui.mean():5.0f} {its.mean():9.2f} {its.max():5d} "
                  f"{iterated.mean() / n:8.2f} {per * const.mean():6.1f} "
                  f"{mui.mean() / const.mean():9.1f} {per * whole.mean():6.0f} "
                  f"{whole.mean() / const.mean():11.1f}")


if __name__ == "__main__":
    main()
