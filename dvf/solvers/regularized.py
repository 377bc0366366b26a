"""Regularised friction through scipy: ``[run] solver = "regularized"``.

The baseline most users write first (``docs/model.md``, numerical methods): ``sign(dv)``
replaced by ``tanh(dv/eps)``, so every interface carries ``mu_d P tanh(dv/eps)``
and the model becomes a smooth ODE, integrated by
:func:`scipy.integrate.solve_ivp` (``method`` = ``RK45``, ``LSODA``, ``Radau``
or ``BDF``, tolerances ``rtol`` / ``atol``). It is given its best chance: the
implicit methods get the analytic tridiagonal Jacobian (sparse for ``Radau`` /
``BDF``, banded for ``LSODA``).

What it cannot do, by construction:

* there is **no static coefficient**: ``mu_s`` is ignored (a stuck interface is
  one where ``tanh`` has not saturated), so nothing holds a load between
  ``mu_d P`` and ``mu_s P``;
* stuck plugs **creep**: layers of a plug differ by velocities of order
  ``eps``, and a plug held by a plate slides at order ``eps``, so the error is
  of order ``eps`` however tight the tolerances;
* plugs are **found with a tolerance**: neighbouring layers within
  ``plug_tol`` are one cluster (default ``10 eps``: inside a plug carrying a
  force ``q`` the velocity steps are ``eps atanh(q / mu_d P)``, a few ``eps``
  near the plates), and
  ``convergence_time`` is the first time every neighbouring pair is within it (0
  only if the stack starts so and still is at the first output time after 0).

Its work counter is ``n_rhs`` (right-hand-side evaluations). An ``eps``
above a tenth of the run's largest speed (``max |v0|`` or ``g t_end``) is
refused (:data:`EPS_LIMIT`).
"""

import time

import numpy as np

from .. import validators
from . import base
from ..errors import InputError, RunError
from ..observables import cluster_stats
from .base import Option, OptionSpec, choice, positive

METHODS = ("RK45", "LSODA", "Radau", "BDF")
OPTIONS = OptionSpec(
    Option("eps", positive, 1e-3, "velocity scale of tanh(dv/eps) (m/s)"),
    Option("method", choice(METHODS), "Radau",
           "scipy.integrate.solve_ivp method"),
    Option("rtol", positive, 1e-6, "relative tolerance of solve_ivp"),
    Option("atol", positive, 1e-9, "absolute tolerance of solve_ivp (m/s)"),
    Option("plug_tol", lambda v, key: validators.real(v, key, minimum=0.0),
           lambda opts, t_end: 10 * opts["eps"],
           "neighbours within this velocity (m/s) are one cluster; default 10 eps"))
#: eps must be at most this fraction of the largest speed of the run (initial speeds and
#: g t_end), or the regularised friction is a viscosity and the answer means nothing
EPS_LIMIT = 0.1


class _WallLimit(Exception):
    pass


def _limited(rhs, t0, limit):
    """``rhs`` that gives up (raises) once ``limit`` seconds have passed since ``t0``."""
    def fun(t, v):
        if time.perf_counter() - t0 > limit:
            raise _WallLimit
        return rhs(t, v)
    return fun


def _system(scene, eps):
    m = np.asarray(scene.mass, float)
    cd = np.asarray(scene.dynamic_capacity, float)
    n = m.size
    rough_a = scene.plate_a == "rough"
    rough_b = scene.plate_b == "rough"
    gz = float(scene.gz)
    dv = np.empty(n + 1)

    def gaps(v):
        dv[1:n] = v[1:] - v[:-1]
        dv[0] = v[0] if rough_a else 0.0
        dv[n] = -v[-1] if rough_b else 0.0
        return dv

    def rhs(t, v):
        q = cd * np.tanh(gaps(v) / eps)
        return gz + (q[1:] - q[:-1]) / m

    def slopes(v):
        th = np.tanh(gaps(v) / eps)
        return cd * (1.0 - th * th) / eps  # d q_j / d (gap_j)

    def jac_sparse(t, v):
        s = slopes(v)
        diag = -(s[:-1] + s[1:]) / m
        upper = s[1:n] / m[:-1]
        lower = s[1:n] / m[1:]
        from scipy import sparse

        return sparse.diags([lower, diag, upper], [-1, 0, 1], format="csc")

    def jac_banded(t, v):
        s = slopes(v)
        ab = np.zeros((3, n))
        ab[0, 1:] = s[1:n] / m[:-1]  # J[i-1, i]
        ab[1] = -(s[:-1] + s[1:]) / m
        ab[2, :-1] = s[1:n] / m[1:]  # J[i+1, i]
        return ab

    return rhs, jac_sparse, jac_banded


def _reporting(fun, progress, row, members, t_end, before, expected):
    """``fun`` that also calls ``progress`` about every ``base.SLICE_SECONDS`` from inside
    the integration, with the member's estimated share of its evaluations: those done
    over ``expected`` (the mean of the members already finished), and never less
    than its share of simulated time. The first member has only the latter, which
    lags where the start is stiff (most evaluations come first)."""
    state = {"calls": 0, "next": time.perf_counter() + base.SLICE_SECONDS}

    def reporting(t, v):
        state["calls"] += 1
        now = time.perf_counter()
        if now >= state["next"]:
            state["next"] = now + base.SLICE_SECONDS
            share = max(t / (t_end or 1.0), state["calls"] / expected if expected else 0.0)
            progress(row, members, min(max(share, 0.0), 0.99), before + state["calls"])
        return fun(t, v)

    return reporting


def _solve(job):
    """The regularised model's part of :meth:`dvf.solvers.base.Solver.solve`: every
    member integrated by :func:`scipy.integrate.solve_ivp`.

    Options ``eps``, ``method``, ``rtol``, ``atol``, ``plug_tol``; keyword
    ``wall_limit`` (s): give up on a member after that much wall time
    (:class:`dvf.errors.RunError`). It keeps velocities only; the observables are
    computed from them (:func:`dvf.observables.cluster_stats`).
    """
    scene, v0, opts, progress = job.scene, job.v0, job.options, job.progress
    wall_limit = job.keywords["wall_limit"]
    members, n = v0.shape
    eps, method, plug_tol = float(opts["eps"]), opts["method"], float(opts["plug_tol"])
    rtol, atol = float(opts["rtol"]), float(opts["atol"])
    times = np.asarray(scene.times, dtype=float)
    speed = max(float(np.abs(v0).max()), abs(float(scene.gz)) * float(scene.t_end))
    if speed > 0.0 and eps > EPS_LIMIT * speed:  # (nothing moves at all: nothing to judge)
        raise InputError("run.eps", f"eps = {eps:g} m/s is not small against the flow's speeds "
                         f"(up to {speed:.3g} m/s): tanh(dv/eps) would act as a viscosity, not as "
                         f"friction; the limit is eps <= {EPS_LIMIT:g} x that speed")
    from scipy.integrate import solve_ivp

    rhs, jac_sparse, jac_banded = _system(scene, eps)
    kw = {}
    if method in ("Radau", "BDF"):
        kw["jac"] = jac_sparse
    elif method == "LSODA":
        kw.update(jac=jac_banded, lband=1, uband=1)
    vel = np.empty((members, times.size, n))
    conv = np.full(members, np.nan)
    nfev = np.zeros(members, np.int64)
    wall = np.zeros(members)

    def merged(t, v):
        return np.max(np.abs(np.diff(v))) - plug_tol if n > 1 else -1.0

    merged.direction = -1.0
    for r in range(members):
        t0 = time.perf_counter()
        fun = rhs if wall_limit is None else _limited(rhs, t0, wall_limit)
        if progress.listening:
            fun = _reporting(fun, progress, r, members, float(scene.t_end),
                             int(nfev[:r].sum()), float(nfev[:r].mean()) if r else None)
        try:
            sol = solve_ivp(fun, (0.0, float(scene.t_end)), v0[r], method=method,
                            t_eval=times, rtol=rtol, atol=atol, events=merged, **kw)
        except _WallLimit:
            raise RunError(f"member {r}: regularized {method} at eps = {eps:g} took more than "
                           f"wall_limit = {wall_limit:g} s") from None
        if sol.status < 0:
            raise RunError(f"member {r}: regularized {method} failed: {sol.message}")
        vel[r] = sol.y.T
        # one cluster at t = 0 counts as converged then only if it still is at the first
        # output time after 0 (docs/model.md, convergence time; a stack at rest on an
        # incline breaks at once)
        k = 1 if times[0] == 0.0 and times.size > 1 else 0
        if merged(0.0, v0[r]) <= 0 and merged(times[k], sol.y[:, k]) <= 0:
            conv[r] = 0.0
        elif sol.t_events[0].size:
            conv[r] = sol.t_events[0][0]
        nfev[r] = sol.nfev
        wall[r] = time.perf_counter() - t0
        progress(r + 1, members, 0.0, int(nfev[: r + 1].sum()))
    stats = cluster_stats(vel, scene.plate_a, scene.plate_b, tol=plug_tol,
                          geometry=scene.geometry)
    return base.Solved(convergence_time=conv, work=nfev, wall_time=wall, observables=stats,
                       velocity=vel)


SOLVER = base.Solver(
    name="regularized", work="n_rhs", solving=_solve, options=OPTIONS,
    description="the regularized ODE solver",
    tolerance=5e-2,  # eps = 1e-4 on the contract scenes (no static friction to hold there)
    keywords={"wall_limit": None}, allocates=False)
solve = SOLVER.solve
