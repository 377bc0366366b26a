"""Peers measured beside dvf in the work-precision benchmark (``pip install -e '.[bench]'``).

``solve-nivp`` (``solve_nivp`` on PyPI, a Python toolkit for nonsmooth implicit
ODEs) is given the da Vinci fluid as the index-1 DAE it is written for. State
``y = (v, s, w)``: layer velocities ``v`` (N), the slips ``s_j = v_j - v_{j-1}``
of the frictional interfaces ``j`` (the internal ones and each rough plate, at
rest), and one sign multiplier ``w_j`` per slip. With the descriptor matrix
``A = diag(1, 0, 0)``::

    v_i' = (f_i - c_i w_i + c_{i+1} w_{i+1}) / m_i
    0    = (v_j - v_{j-1}) - s_j
    w_j in sign(s_j)          (its ``SignProjection(y_indices=s, w_indices=w)``)

with ``c_j = mu_d P_j`` where the slip was nonzero at the start of the step and
``mu_s P_j`` where it was zero (its ``pass_prev_state`` option; |s| <= 1e-9 of
a velocity scale counts as zero: the largest initial speed plus ``t_end``
times the body force and the strongest friction per unit mass). Backward Euler with a fixed step and
this coefficient rule is Moreau-Jean, the scheme of ``dvf``'s ``stepping``
solver, so the two are the same discretisation solved two ways: semismooth
Newton on the DAE (sparse analytic Jacobian, SuperLU) against our exact O(N)
prox. As in :mod:`dvf.solvers.stepping`, steps of at most ``dt`` are cut
evenly to land on the output times.
"""

import importlib.util
import time

import numpy as np
import scipy.sparse as sp

from ..errors import RunError
from ..observables import row_stats
from ..solvers import base
from ..solvers.base import allocate, initial_batch


def available():
    """True when solve-nivp is installed."""
    return importlib.util.find_spec("solve_nivp") is not None


def velocity_scale(scene, v0):
    """A speed that is not zero for a start from rest: the largest initial speed plus what
    the body force and the strongest friction per unit mass can add by ``t_end``."""
    return float(np.abs(v0).max()) + scene.t_end * (
        abs(float(scene.gz)) + float(np.max(scene.static_capacity / scene.mass.min())))


class _System:
    """The DAE of one scene in solve-nivp's terms."""

    def __init__(self, scene, scale):
        n = scene.layers
        self.n = n
        rough = [scene.plate_a == "rough"] + [True] * (n - 1) + [scene.plate_b == "rough"]
        self.j = np.nonzero(rough)[0]  # frictional interfaces, 0..n
        k = self.j.size
        self.k = k
        self.m = np.asarray(scene.mass, float)
        self.gz = float(scene.gz)
        self.cd = scene.dynamic_capacity[self.j]
        self.cs = scene.static_capacity[self.j]
        self.zero = 1e-9 * scale
        # s = D v: interface j is between layers j-1 and j (a plate is at rest)
        rows = np.concatenate((np.arange(k), np.arange(k)))
        cols = np.concatenate((self.j, self.j - 1))
        vals = np.concatenate((np.ones(k), -np.ones(k)))
        keep = (cols >= 0) & (cols < n)
        self.D = sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(k, n))
        # v' gets -c_j w_j on layer j and +c_j w_j on layer j-1
        rows = np.concatenate((self.j, self.j - 1))
        cols = np.concatenate((np.arange(k), np.arange(k)))
        keep = (rows >= 0) & (rows < n)
        self._wr, self._wc = rows[keep], cols[keep]
        self._ws = np.concatenate((-np.ones(k), np.ones(k)))[keep]
        self.A = sp.diags(np.concatenate((np.ones(n), np.zeros(2 * k)))).tocsr()
        self._neg_eye = -sp.eye(k, format="csr")
        self._zero_kk = sp.csr_matrix((k, k))

    def coefficients(self, prev):
        s = prev[self.n:self.n + self.k]
        return np.where(np.abs(s) <= self.zero, self.cs, self.cd)

    def force_matrix(self, c):
        """d v'/d w for coefficients ``c`` (sparse N x K)."""
        vals = self._ws * c[self._wc] / self.m[self._wr]
        return sp.csr_matrix((vals, (self._wr, self._wc)), shape=(self.n, self.k))

    def rhs(self, t, y, prev):
        n, k = self.n, self.k
        c = self.coefficients(prev)
        v, s = y[:n], y[n:n + k]
        cw = np.zeros(n + 1)
        cw[self.j] = c * y[n + k:]
        dv = self.gz + (cw[1:] - cw[:n]) / self.m
        return np.concatenate((dv, self.D @ v - s, np.zeros(k)))

    def jac(self, t, y, prev):
        W = self.force_matrix(self.coefficients(prev))
        return sp.bmat([[None, None, W], [self.D, self._neg_eye, None],
                        [None, None, self._zero_kk]], format="csr")

    def initial(self, v):
        s = self.D @ v
        return np.concatenate((v, s, np.sign(s)))


def nivp_solve(scene, v0, *, dt, velocity=True, wall_limit=None):
    """Backward Euler of ``solve_nivp`` on the DAE above, one member after the other.

    Its dense Newton path is used: on these systems its sparse path (taken by
    default from 200 unknowns) stalls with residuals of 1e-4 to 1e-2 after its
    100 iterations at every step size tried, where the dense path converges
    and agrees with :mod:`dvf.solvers.stepping` to 1e-11.
    ``wall_limit`` (s) stops a member between output times.

    Returns a :class:`~dvf.solvers.base.BatchResult` like the solvers
    (counts with the same zero tolerance as the slips;
    ``convergence_time`` is the first step end with one cluster;
    its work counter is ``n_steps``). Raises :class:`RunError` when a step's
    nonlinear solve does not converge.
    """
    from solve_nivp import solve_ivp_ns

    v0 = initial_batch(scene, v0)
    members, n = v0.shape
    times = np.asarray(scene.times, float)
    out = allocate(members, times, n, True)
    vel_out, counts, floats = out.velocity, out.counts, out.floats
    conv = np.full(members, np.nan)
    steps = np.zeros(members, np.int64)
    wall = np.zeros(members)
    ra, rb = scene.plate_a == "rough", scene.plate_b == "rough"
    cum = scene.section_cumulative
    for r in range(members):
        t_start = time.perf_counter()
        sysm = _System(scene, velocity_scale(scene, v0[r]))
        internal = np.nonzero((sysm.j > 0) & (sysm.j < n))[0] + n
        y = sysm.initial(v0[r])
        t = 0.0
        if n == 1 or np.all(np.abs(y[internal]) <= sysm.zero):
            conv[r] = 0.0
        k_s = n + sysm.k
        proj = {"y_indices": np.arange(n, k_s), "w_indices": np.arange(k_s, k_s + sysm.k)}
        for k, t_out in enumerate(times):
            if t_out > t:
                h = (t_out - t) / np.ceil((t_out - t) / dt * (1 - 1e-12))
                ts, ys, _, _, info = solve_ivp_ns(
                    sysm.rhs, (t, t_out), y, method="backward_euler", projection="sign",
                    solver="semismooth_newton", projection_opts=proj,
                    solver_opts={"rhs_jac": sysm.jac, "sparse": False},
                    integrator_opts={"pass_prev_state": True}, A=sysm.A, adaptive=False, h0=h)
                failed = [i for i in info if not i[1]]
                if failed:
                    raise RunError(f"solve-nivp: {len(failed)} of {len(info)} nonlinear solves "
                                   f"did not converge (dt = {dt:g}, member {r})")
                steps[r] += len(ts) - 1
                if np.isnan(conv[r]):
                    one = np.all(np.abs(ys[1:, internal]) <= sysm.zero, axis=1)
                    if one.any():
                        conv[r] = ts[1:][np.argmax(one)]
                y, t = ys[-1], float(ts[-1])
                if wall_limit is not None and time.perf_counter() - t_start > wall_limit:
                    raise RunError(f"solve-nivp: over the wall-clock limit of {wall_limit:g} s "
                                   f"at t = {t:g} of {scene.t_end:g}")
            vel_out[r, k] = y[:n]
            row_stats(vel_out[r, k], ra, rb, sysm.zero, cum, counts[r], k, floats[r])
        wall[r] = time.perf_counter() - t_start
    return base.BatchResult(solver="solve-nivp", times=times, initial_velocity=v0,
                            observables=out.observables(), convergence_time=conv,
                            work={"n_steps": steps}, wall_time=wall,
                            velocity=out.velocity if velocity else None)
