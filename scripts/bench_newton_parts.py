"""What one Newton iteration of the mu(I) step costs, part by part, per interface.

The white-noise channel of ``scripts/bench_mu_of_i.py`` is stepped whole K times (default
30: it is still coarsening, its plugs breaking); then the next whole step is timed, and
each part of an iteration (dvf/solvers/stepping/_mui.py) is timed alone on the whole
stack at that state: the residual (with the flags of what is unsolved), the test of what
is unsolved, the blocks (from the flags), the Newton direction (the Hessian, its
tridiagonal solve, the box and a bound on E's change), E's change along it, the line
search and a whole iteration. Each part is the fastest of 7 repeats, in ns per interface. The
whole step costs more per interface iterated than one iteration over the stack and its
blocks: its later iterations go over many small blocks (2 REACH + 1 interfaces around
each one unsolved), and line searches that backtrack evaluate E's change again; this
script does not take those apart.

    python scripts/bench_newton_parts.py [--layers N] [--steps K]

Figures vary with the machine's load: compare parts within one run.
"""

import argparse
import time

import numpy as np

import dvf
from bench_mu_of_i import DT, scenes
from dvf.solvers.stepping import _mui
from dvf.solvers.stepping._tv import tv_work



def fastest(fn, n, repeats=7):
    """The fastest of ``repeats`` calls of ``fn``, in ns per interface of ``n``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e9


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=30, help="whole steps before the one timed")
    args = ap.parse_args()
    n = args.layers
    table = dict(scenes(n))["white-noise channel"]
    sc = dvf.Scene.from_dict({**table, "run": {"t_end": 1.0, "samples": 2, "dt": DT}})
    m = np.ascontiguousarray(sc.mass, dtype=float)
    law = tuple(np.ascontiguousarray(np.broadcast_to(x, n + 1), dtype=float)
                for x in (sc.mu_s * sc.pressure, sc.mu_2 * sc.pressure, sc.slip_scale))
    system = (m, law, DT)
    plates = (sc.plate_a == "rough", sc.plate_b == "rough")
    work, segs = np.zeros((_mui.N_WORK, n + 2)), np.zeros((4, n + 2), np.int64)
    prox, keep = (np.zeros(n + 1), tv_work(n)), (np.zeros(n), np.zeros(n + 1))
    v, q, y, spent = sc.initial_velocities(1)[0].copy(), np.zeros(n + 1), np.zeros(n), \
        np.zeros(3, np.int64)
    for _ in range(args.steps):
        _mui.mui_advance(v, sc.gz, system, plates, q, y, (work, segs), prox, keep, spent)
    t0 = time.perf_counter()
    _mui.mui_advance(v.copy(), sc.gz, system, plates, q.copy(), y, (work, segs), prox, keep,
                     spent)
    whole = time.perf_counter() - t0
    print(f"white-noise channel, {n} layers, step {args.steps + 1} solved whole: "
          f"{whole / n * 1e9:.1f} ns a layer, {spent[0]} iterations, "
          f"{spent[2] / n:.2f} interfaces iterated a layer: "
          f"{whole / max(spent[2], 1) * 1e9:.1f} ns an interface iterated")
    # the step's start as mui_step sets it up: every interface of the stack one block
    y[:] = v + DT * sc.gz
    active, kk, sv, f = work[0], work[1], work[2], work[10]
    rows = (active, work[13], kk, work[14])
    qs = q.copy()
    _mui._setup(y, system, plates, qs, work)
    work[11] = 0.0
    vs = np.zeros(n)
    lo, hi = np.int64(0), np.int64(n)
    cand, blocks = segs[:2].copy(), segs[2:].copy()
    cand[0, 0], cand[1, 0] = -1, n + 1
    _mui._residual(qs, y, system, rows, vs, sv, f, lo, hi)
    slope, bound = _mui._direction(lo, hi, system, active, qs, f, vs, work)

    def iteration():
        _mui._newton(lo, hi, y, system, active, qs.copy(), vs.copy(), f.copy(), work)


    parts = [
        ("residual, velocities and what is unsolved (_residual)",
         lambda: _mui._residual(qs, y, system, rows, vs, sv, f, lo, hi)),
        ("what is unsolved (_unsolved)",
         lambda: _mui._unsolved(qs, f, sv, kk, law, active, lo, hi)),
        ("the blocks, from every interface (_blocks)",
         lambda: _mui._blocks(work[14], n, cand, np.int64(1), blocks)),
        ("Newton direction: Hessian, solve, box, bound (_direction)",
         lambda: _mui._direction(lo, hi, system, active, qs, f, vs, work)),
        ("E's change along it (_energy_change)",
         lambda: _mui._energy_change(qs, work[3], 1.0, vs, system, work[13], active, lo, hi)),
        ("line search (_search)",
         lambda: _mui._search(lo, hi, slope, bound, y, system, active, qs, vs, f, work)),
        ("one iteration (_newton, with three array copies)", iteration),
    ]
    print("ns an interface, on the whole stack at that state:")
    for name, fn in parts:
        print(f"  {name:64s} {fastest(fn, n):6.1f}")



if __name__ == "__main__":
    main()
