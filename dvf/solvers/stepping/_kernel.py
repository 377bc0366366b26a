"""Compiled core of the Moreau-Jean time-stepping solver (physics.md section 6).

One implicit Euler step in velocities of size ``h`` is the weighted TV proximal
problem of :mod:`._tv` with ``y_i = v_i + h g cos(tilt)`` and edge weights
``h mu_s P`` at interfaces stuck at the last step (equal velocities; a rough
plate with the layer at rest) and ``h mu_d P`` at sliding ones. Steps are
at most ``dt`` long: each interval between output times is cut into equal
steps, so the last one lands exactly on the output time.
"""

import numpy as np

from ...observables import row_stats
from .._jit import jit
from ._tv import tv_prox


@jit
def _record(v, rough_a, rough_b, r, k, vel_out, keep_vel, counts, extw):
    if keep_vel:
        for i in range(v.shape[0]):
            vel_out[r, k, i] = v[i]
    # clusters are runs of exactly equal velocities: the prox copies them exactly
    extw[r, k] = row_stats(v, rough_a, rough_b, 0.0, counts[r], k)


@jit
def _one_cluster(v):
    for i in range(1, v.shape[0]):
        if v[i] != v[0]:
            return False
    return True


@jit
def run_steps(v0, model, run, out):
    """Step every member (row of ``v0``) through the output times.

    ``model = (m, gz, cd, cs)``: layer masses, body force per unit mass, ``mu_d P``
    and ``mu_s P`` per interface; ``run = (times, dt, max_steps, rough_a, rough_b,
    keep_vel)``; ``out = (vel_out, counts, extw, scalars, status)``: ``scalars[r]``
    receives the convergence time (first step end with one cluster; NaN if none) and
    the steps taken, ``status[r]`` 1 if ``max_steps`` ran out.
    """
    m, gz, cd, cs = model
    times, dt, max_steps, rough_a, rough_b, keep_vel = run
    vel_out, counts, extw, scalars, status = out
    members, n = v0.shape
    nt = times.shape[0]
    v = np.empty(n)
    y = np.empty(n)
    lam = np.empty(n + 1)
    x = np.empty(2 * n + 4)
    a = np.empty(2 * n + 4)
    b = np.empty(2 * n + 4)
    tm = np.empty(n)
    tp = np.empty(n)
    for r in range(members):
        for i in range(n):
            v[i] = v0[r, i]
        t = 0.0
        steps = 0
        conv = 0.0 if _one_cluster(v) else np.nan
        status[r] = 0
        for k in range(nt):
            target = times[k]
            span = target - t
            # equal steps of at most dt that end exactly on the output time (no sliver
            # steps from accumulated rounding)
            count = int(np.ceil(span / dt * (1.0 - 1e-12))) if span > 0.0 else 0
            t_start = t
            for s in range(count):
                if steps >= max_steps:
                    status[r] = 1
                    break
                h = span / count
                t_new = target if s == count - 1 else t_start + (s + 1) * h
                # weights: static where stuck at the last step, dynamic where sliding
                lam[0] = h * (cs[0] if (rough_a and v[0] == 0.0) else cd[0])
                lam[n] = h * (cs[n] if (rough_b and v[n - 1] == 0.0) else cd[n])
                for j in range(1, n):
                    lam[j] = h * (cs[j] if v[j] == v[j - 1] else cd[j])
                if not rough_a:
                    lam[0] = 0.0
                if not rough_b:
                    lam[n] = 0.0
                for i in range(n):
                    y[i] = v[i] + h * gz
                tv_prox(y, m, lam, v, x, a, b, tm, tp)
                t = t_new
                steps += 1
                if np.isnan(conv) and _one_cluster(v):
                    conv = t
            _record(v, rough_a, rough_b, r, k, vel_out, keep_vel, counts, extw)
        scalars[r, 0] = conv
        scalars[r, 1] = steps
