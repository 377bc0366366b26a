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
and ``mu_s P`` sticks. With ``[packing]`` every coefficient follows the packing of its
interface, advanced after each step (:mod:`._packing`). Its work counter is ``n_steps``.
"""

import time

import numpy as np

from ... import packing as packing_law
from ...errors import InputError, RunError
from ...jit import load
from ...scene import MUI_RANGE
from .. import base
from ..base import Option, OptionSpec, positive
from . import _kernel as kernel
from ._mui import MAX_ITER, SNAP_ITER, SPLIT_MAX
from ._tv import tv_prox, tv_work  # the prox step, public for the benchmarks

__all__ = ["SOLVER", "solve", "rate_dependent", "tv_prox", "tv_work"]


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


def _solve(job):
    """The time-stepping solver's part of :meth:`dvf.solvers.base.Solver.solve`.

    Option ``dt`` (``[run] dt``, or the keyword); keyword ``max_steps`` (None: what
    the run needs). It keeps velocities only. The kernel runs a bounded number of
    steps a call (about :data:`dvf.solvers.base.SLICE_SECONDS`), so Ctrl-C stops a
    run at once and ``progress`` is called between calls (the share of the member's
    steps done, which with a fixed ``dt`` is its share of simulated time) and after
    every member.
    """
    scene, v0, out, progress = job.scene, job.v0, job.out, job.progress
    members, n = v0.shape
    dt = float(job.options["dt"])
    times = job.times
    nt = times.size
    max_steps = job.keywords["max_steps"]
    if max_steps is None:
        max_steps = int(min(2**62, scene.t_end / dt + 2 * nt + 10))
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
    pack, phi_out = _packing_of(scene, cd, cs, c2, members, nt, job.keep.velocity)
    if pack[0].size:  # the capacities the packing changes: copies of the scene's
        cd, cs, c2 = cd.copy(), cs.copy(), c2.copy()
    model = (m, float(scene.gz), cd, cs, c2, us, isc)
    iterations = np.zeros(members, np.int64)
    iterations_max = np.zeros(members, np.int64)
    retries = np.zeros(members, np.int64)
    largest_i = np.zeros(members)
    run = (times, dt, max_steps, scene.plate_a == "rough", scene.plate_b == "rough",
           job.keep.velocity, scene.section_cumulative)
    state = (np.empty(n), np.zeros(kernel.N_SF), np.zeros(kernel.N_SI, np.int64), np.zeros(n + 1),
             np.empty(n + 1))
    budget = max(1, (1 << 20) // n)  # steps per kernel call; adapted to about 0.2 s
    scratch = None
    if members:  # compiled or loaded here, so that no member's wall time includes it
        load(kernel.step_work, n, bool(c2.size), state[2])
        scratch = kernel.step_work(n, bool(c2.size), state[2])
        load(kernel.run_member, v0[0], model, run,
             (out.velocity[:1], out.counts[:1], out.floats[:1], phi_out[:1]), state, budget, pack,
             scratch)
    for r in range(members):
        t0 = time.perf_counter()
        rows = slice(r, r + 1)
        state[2][kernel.S_PHASE] = kernel.NEW_MEMBER
        while True:  # a kernel call at a time: Ctrl-C and progress between calls
            t_call = time.perf_counter()
            done = kernel.run_member(v0[r], model, run,
                                     (out.velocity[rows], out.counts[rows], out.floats[rows],
                                      phi_out[rows] if phi_out.shape[0] > 1 else phi_out),
                                     state, budget, pack, scratch)
            spent = time.perf_counter() - t_call
            if done:
                break
            budget = int(min(max(1, budget * base.SLICE_SECONDS / max(spent, 1e-6)), 1 << 40))
            # fixed dt: the share of time is the share of steps
            progress(r, members, float(state[1][kernel.F_NOW]) / float(scene.t_end),
                     int(steps[:r].sum() + state[2][kernel.S_STEPS]))
        conv[r] = state[1][kernel.F_CONV]
        steps[r] = state[2][kernel.S_STEPS]
        wall[r] = time.perf_counter() - t0
        if state[2][kernel.S_STATUS] == kernel.OUT_OF_STEPS:
            raise RunError(f"member {r}: more than {max_steps} steps")
        if state[2][kernel.S_STATUS] == kernel.BAD_PACKING:
            raise RunError(packing_error(scene, state, r))
        if state[2][kernel.S_STATUS] == kernel.NOT_SOLVED:
            raise RunError(f"member {r}: a mu(I) step at t = {state[1][kernel.F_NOW]:.6g} s did "
                           f"not solve to its tolerance in {MAX_ITER} Newton iterations "
                           f"(and up to {SNAP_ITER} more putting forces on their static "
                           "bounds), "
                           f"from either start, whole or in up to {SPLIT_MAX} substeps; "
                           "try a smaller run.dt")
        iterations[r] = state[2][kernel.S_ITER]
        iterations_max[r] = state[2][kernel.S_ITER_MAX]
        retries[r] = state[2][kernel.S_RETRY]
        largest_i[r] = state[1][kernel.F_IMAX]
        progress(r + 1, members, 0.0, int(steps[: r + 1].sum()))
    extras = {}
    if rate_dependent(scene):
        extras = {"solve_iterations": iterations, "solve_iterations_max": iterations_max,
                  "solve_retries": retries, "max_inertial_number": largest_i}
    kept = phi_out if pack[0].size and job.keep.velocity else None
    return base.Solved(convergence_time=conv, work=steps, wall_time=wall, extras=extras,
                       packing=kept)


def _packing_of(scene, cd, cs, c2, members, nt, keep):
    """The kernel's ``pack`` for ``scene`` (see :func:`._kernel.run_member`; empty arrays
    without packing) and the array the packing is kept in (``(members, time,
    interface)``; a placeholder where it is not kept)."""
    p = scene.packing
    if p is None:
        empty = np.zeros(0)
        return (empty, (np.zeros(0, np.uint8), empty, empty, empty, empty, empty, empty,
                        empty, empty)), np.zeros((1, 1, 1))
    on = packing_law.frictional(scene)
    pa = np.where(on, scene.pressure * scene.area, 0.0)
    coef = np.array([p.dilatancy, p.phi_c, p.a, scene.width])
    ai = np.zeros(0)
    if scene.friction == "mu_of_i":  # phi_eq = phi_c - a I, I = |slip| / isc
        ai = np.where(on, p.a / np.where(on, scene.inertial_scale, 1.0), 0.0)
    law = (on.astype(np.uint8), pa, coef, ai, cd, cs, c2, np.empty(scene.layers + 2),
           np.empty(scene.layers + 1))
    phi_out = np.full((members, nt, scene.layers + 1) if keep else (1, 1, 1), np.nan)
    return (np.ascontiguousarray(p.phi_0, dtype=float), law), phi_out


def packing_error(scene, state, member):
    """The message of a run the packing stopped: which interface, when, and why."""
    v = state[0]
    j = int(state[2][kernel.S_BAD])
    t = float(state[1][kernel.F_NOW])
    phi = float(state[4][j])
    p = scene.packing
    slip = (v[j] if j < v.size else 0.0) - (v[j - 1] if j > 0 else 0.0)
    eq = p.phi_c
    if scene.friction == "mu_of_i" and p.a:  # as the kernel: phi_eq = phi_c - a I
        eq = p.phi_c - p.a * abs(slip) / float(scene.inertial_scale[j])
    if not eq > 0:
        return (f"member {member}: at t = {t:.6g} s phi_eq = phi_c - a I = {eq:.4g} <= 0 at "
                f"interface {j}: packing.a = {p.a:g} is too large for the inertial numbers this "
                "flow reaches; lower packing.a")
    mu = float((scene.mu_d if scene.friction == "constant" else scene.mu_s)[j])
    return (f"member {member}: at t = {t:.6g} s the friction at interface {j} went negative "
            f"(mu + K (phi - phi_eq) = {mu + p.dilatancy * (phi - eq):.4g}, phi = {phi:.4g}, "
            f"phi_eq = {eq:.4g}); lower packing.dilatancy or packing.a")


def rate_dependent(scene):
    """Whether ``scene`` needs the mu(I) step: friction.law = "mu_of_i" with mu_2 > mu_s
    (with mu_2 = mu_s everywhere mu(I) is the constant mu_s, and the constant-friction
    step is exact)."""
    return scene.friction == "mu_of_i" and bool(np.any(scene.mu_2 > scene.mu_s))


#: the mu(I) step's per-member results (rate-dependent scenes only)
EXTRAS = {
    "solve_iterations": ("Newton iterations of the run", "1", "mu(I) friction: Newton "
                         "iterations of all the implicit steps of the member, failed "
                         "attempts included"),
    "solve_iterations_max": ("most Newton iterations of a step", "1", "mu(I) friction: the "
                             "most Newton iterations one implicit step of the member needed, "
                             "failed attempts included"),
    "solve_retries": ("steps solved on a retry", "1", "mu(I) friction: implicit steps whose "
                      "first solve failed, solved from the constant-friction step's forces "
                      "or in substeps"),
    "max_inertial_number": ("largest inertial number reached", "1", "mu(I) friction: the "
                            "largest I of any interface at any step end of the member; "
                            "mu(I) was fitted to flows with I up to about "
                            f"{MUI_RANGE:g} (Jop, Forterre and Pouliquen 2006)"),
}

SOLVER = base.Solver(
    kernels=(kernel.run_member, kernel.step_work),
    name="stepping", work="n_steps", solving=_solve, options=OPTIONS,
    description="the implicit time-stepping solver",
    tolerance=2e-2,  # first order: relative velocity error at the default dt on the contract scenes
    laws=("constant", "mu_of_i"), packing=True, keywords={"max_steps": None}, extras=EXTRAS)
solve = SOLVER.solve
