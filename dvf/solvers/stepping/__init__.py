"""Moreau-Jean time-stepping (``docs/model.md``, numerical methods).

``[run] solver = "stepping"``, option ``dt``.

Implicit Euler in velocities; every step is an exact weighted total-variation
proximal problem solved in O(N) by dynamic programming (:mod:`._tv`), so plugs
are exactly equal velocities and the count observables of the exact solver
apply unchanged. First order in ``dt``; exact in one step when both plates are
smooth and ``mu_s = mu_d`` (E6). Static friction enters through the weights:
``mu_s P`` at interfaces that were stuck at the end of the last step, ``mu_d
P`` at sliding ones, and ``mu_s P`` again where a sliding interface meets its
neighbour during the step, so that a meeting that needs a force between ``mu_d P``
and ``mu_s P`` sticks. Its work counter is ``n_steps``.
"""

import time

import numpy as np

from ...errors import InputError, RunError
from .. import base
from ..base import Option, OptionSpec, allocate, initial_batch, positive
from . import _kernel as S
from ._mui import MAX_ITER, SPLIT_MAX
from ._tv import tv_prox, tv_work  # the prox step, public for the benchmarks

__all__ = ["NAME", "OPTIONS", "WORK", "TOLERANCE", "solve", "tv_prox", "tv_work"]

NAME = "stepping"
WORK = "n_steps"
#: friction laws it runs (``[friction] law``)
LAWS = ("constant", "mu_of_i")
TOLERANCE = 2e-2  # first order: relative velocity error at the default dt on the contract scenes


#: the most steps a run may plan: far beyond a day of stepping on one layer (30 ns a
#: step), and within the step counter and the time's resolution (t_end 2^-52 a step)
MAX_STEPS = 10**12


def _dt_within_run(options, t_end):
    dt = options["dt"]
    if t_end > 0 and dt > t_end:
        raise InputError("run.dt", f"dt = {dt:g} s exceeds t_end = {t_end:g} s: one step "
                         "would be the whole run (the limit is dt <= t_end)")
    if t_end > 0 and t_end / dt > MAX_STEPS:
        raise InputError("run.dt", f"dt = {dt:g} s makes {t_end / dt:.3g} steps to t_end = "
                         f"{t_end:g} s, beyond the {MAX_STEPS:.0e} a run may take")


OPTIONS = OptionSpec(
    Option("dt", positive, lambda opts, t_end: t_end / 1000 if t_end > 0 else 1.0,
           "largest step (s); default t_end / 1000"),
    finish=_dt_within_run)


def solve(scene, v0, *, velocity=True, forces=False, events=False, diagnostics=False,
          max_steps=None, progress=None, **options):
    """Run the time-stepping solver on ``v0`` (members x N); same result as the exact solver.

    ``dt`` (keyword) overrides ``[run] dt``. Forces, event logs and diagnostics
    are not available (they stay None / empty). The kernel runs a bounded number
    of steps a call (about 0.2 s), so Ctrl-C stops a run at once and ``progress``
    is called between calls (the share of the member's steps done, which with a
    fixed ``dt`` is its share of simulated time) and after every member.
    """
    v0 = initial_batch(scene, v0)
    members, n = v0.shape
    dt = float(OPTIONS.merge(scene, options)["dt"])
    times = np.asarray(scene.times, dtype=float)
    nt = times.size
    if max_steps is None:
        max_steps = int(min(2**62, scene.t_end / dt + 2 * nt + 10))
    out = allocate(members, times, n, velocity)
    conv = np.full(members, np.nan)
    steps = np.zeros(members, np.int64)
    m = np.ascontiguousarray(scene.mass, dtype=float)
    cd = scene.dynamic_capacity
    cs = scene.static_capacity
    wall = np.zeros(members)
    c2, us, isc = np.zeros(0), np.zeros(0), np.zeros(0)
    if rate_dependent(scene):
        c2, us = scene.rate_capacity, np.asarray(scene.slip_scale, dtype=float)
        isc = np.asarray(scene.inertial_scale, dtype=float)
    model = (m, float(scene.gz), cd, cs, c2, us, isc)
    iterations = np.zeros(members, np.int64)
    iterations_max = np.zeros(members, np.int64)
    retries = np.zeros(members, np.int64)
    largest_i = np.zeros(members)
    run = (times, dt, max_steps, scene.plate_a == "rough", scene.plate_b == "rough",
           bool(velocity), scene.section_cumulative)
    state = (np.empty(n), np.zeros(S.N_SF), np.zeros(S.N_SI, np.int64), np.zeros(n + 1))
    budget = max(1, (1 << 20) // n)  # steps per kernel call; adapted to about 0.2 s
    for r in range(members):
        t0 = time.perf_counter()
        rows = slice(r, r + 1)
        state[2][S.S_PHASE] = S.NEW_MEMBER
        while True:  # a kernel call at a time: Ctrl-C and progress between calls
            t_call = time.perf_counter()
            done = S.run_member(v0[r], model, run,
                                (out.velocity[rows], out.counts[rows], out.extw[rows]),
                                state, budget)
            spent = time.perf_counter() - t_call
            if done:
                break
            budget = int(min(max(1, budget * base.SLICE_SECONDS / max(spent, 1e-6)), 1 << 40))
            if progress is not None:  # fixed dt: the share of time is the share of steps
                progress(r, members, min(float(state[1][S.F_NOW]) / float(scene.t_end), 0.99),
                         int(steps[:r].sum() + state[2][S.S_STEPS]))
        conv[r] = state[1][S.F_CONV]
        steps[r] = state[2][S.S_STEPS]
        wall[r] = time.perf_counter() - t0
        if state[2][S.S_STATUS] == S.OUT_OF_STEPS:
            raise RunError(f"member {r}: more than {max_steps} steps")
        if state[2][S.S_STATUS] == S.NOT_SOLVED:
            raise RunError(f"member {r}: a mu(I) step at t = {state[1][S.F_NOW]:.6g} s did "
                           f"not solve to its tolerance in {MAX_ITER} Newton iterations, "
                           f"from either start, whole or in up to {SPLIT_MAX} substeps; "
                           "try a smaller run.dt")
        iterations[r] = state[2][S.S_ITER]
        iterations_max[r] = state[2][S.S_ITER_MAX]
        retries[r] = state[2][S.S_RETRY]
        largest_i[r] = state[1][S.F_IMAX]
        if progress is not None:
            progress(r + 1, members, 0.0, int(steps[: r + 1].sum()))
    rate = rate_dependent(scene)
    return base.result(NAME, times, v0, out, conv, {WORK: steps}, wall,
                       solve_iterations=iterations if rate else None,
                       solve_iterations_max=iterations_max if rate else None,
                       solve_retries=retries if rate else None,
                       max_inertial_number=largest_i if rate else None)


def rate_dependent(scene):
    """Whether ``scene`` needs the mu(I) step: friction.law = "mu_of_i" with mu_2 > mu_s
    (with mu_2 = mu_s everywhere mu(I) is the constant mu_s, and the constant-friction
    step is exact)."""
    return scene.friction == "mu_of_i" and bool(np.any(scene.mu_2 > scene.mu_s))
