"""One implicit step with rate-dependent friction mu(I) (``docs/model.md``, "Rate-dependent
friction"): a damped semismooth Newton method on the interface forces, O(N) a step.

The step minimises ``sum m_i/2 (v_i - y_i)^2 + h sum_j Phi_j(s_j)`` over the velocities,
``s_j`` the slip across interface ``j`` and ``Phi_j`` convex with the static threshold
``cs_j = mu_s P_j`` as its kink at 0 and slope ``P_j mu_j(I)`` beyond. Its dual in the
forces ``q_j`` is smooth and strictly convex on the box ``|q_j| < c2_j = mu_2 P_j``:

    E(q) = sum_j G_j(q_j) + 1/(2h) sum_i m_i v_i(q)^2,
    v_i(q) = y_i + (h / m_i) (q_(i+1) - q_i)        (0-based layers, interfaces 0..N),

``G_j' = g_j``, the slip that force ``q`` drives: 0 while ``|q| <= cs`` (stuck), else
``sign(q) u (|q| - cs) / (c2 - |q|)`` with ``u = i_0 sqrt(P / rho)``. Its gradient is
``g(q) - s(q)`` and its Hessian ``diag(g'(q)) + h D M^-1 D^T``, tridiagonal and positive
definite: each Newton step is one O(N) tridiagonal solve, and a backtracking (Armijo)
line search that keeps ``|q| < c2`` makes the iteration converge from any start (E is
strictly convex with its level sets inside the box); near the solution the step is
Newton's on a piecewise-smooth gradient and converges superlinearly once the stuck
set has settled. Stuck interfaces then get exactly equal velocities (each cluster its
momentum-weighted velocity), so plugs are exact as in the constant-friction step.
"""

import numpy as np

from .._jit import jit, jit_inline

#: the step is solved when every slip equation holds to this, relative to the velocity
#: scale at its interface (the largest of its two layers' velocities, before and after)
TOL = 1e-10
#: where the slip law is extremely steep (i_0 of 10^6 and more) even the float64 rounding
#: of a force drives more slip than TOL allows: a step is then solved once its forces
#: are within this of exact, relative to mu_2 P (about 500 ulps)
FORCE_ROUNDING = 1e-13
#: Newton iterations allowed a step (the solve stops with an error past them)
MAX_ITER = 100


@jit_inline
def _slip(q, cs, c2, u):
    a = abs(q)
    if a <= cs:
        return 0.0
    s = u * (a - cs) / (c2 - a)
    return s if q > 0.0 else -s


@jit_inline
def _g_change(a, b, cs, c2, u):
    """``G(b) - G(a)`` for force sizes ``a, b < c2``, without cancellation: ``G(x) = u ((c2
    - cs) ln((c2 - cs) / (c2 - x)) - (x - cs))`` above ``cs``, 0 below."""
    if a <= cs and b <= cs:
        return 0.0
    w = c2 - cs
    if a > cs and b > cs:
        return u * (w * np.log1p((b - a) / (c2 - b)) - (b - a))
    if b > cs:
        return u * (w * np.log(w / (c2 - b)) - (b - cs))
    return -u * (w * np.log(w / (c2 - a)) - (a - cs))


@jit
def _energy_change(q, d, t, v, m, cs, c2, us, h, active):
    """``E(q + t d) - E(q)`` computed as a sum of small terms (E itself is large next to
    its changes near the solution, so differencing two values of E would lose them);
    ``v`` are the velocities at ``q``. +inf outside the box."""
    n = v.shape[0]
    de = 0.0
    for j in range(n + 1):
        if not active[j]:
            continue
        b = abs(q[j] + t * d[j])
        if b >= c2[j]:
            return np.inf
        de += _g_change(abs(q[j]), b, cs[j], c2[j], us[j])
    for i in range(n):
        dd = t * (d[i + 1] - d[i])  # m_i dv_i / h
        de += dd * (v[i] + 0.5 * h / m[i] * dd)
    return de


@jit_inline
def _across(w, j):
    """The slip across interface ``j`` of layer velocities ``w``, B side minus A side
    (the plates at rest)."""
    n = w.shape[0]
    if j == 0:
        return w[0]
    if j == n:
        return -w[n - 1]
    return w[j] - w[j - 1]


@jit_inline
def _scale(j, y, v, c2, m, h):
    """The velocity scale at interface ``j``: the largest of its two layers' velocities,
    before (``y``, which includes the step's body-force impulse) and after (``v``) the
    step. Where both are 0 the rounding floor of :func:`_unsolved` is what is left."""
    n = y.shape[0]
    scale = 0.0
    for i in (j - 1, j):
        if 0 <= i < n:
            a = abs(y[i])
            b = abs(v[i])
            if a > scale:
                scale = a
            if b > scale:
                scale = b
    return scale


@jit
def _unsolved(q, f, y, v, m, cs, c2, us, h, active):
    """How far the worst slip equation is from solved: ``|f_j|`` over what is asked of it,
    :data:`TOL` of the velocity scale at that interface (:func:`_scale`) or the slip
    that an error of :data:`FORCE_ROUNDING` x ``mu_2 P`` in ``q_j`` drives, whichever is
    larger (the latter only where the slip law is extremely steep); at most 1: solved."""
    n = f.shape[0] - 1
    worst = 0.0
    for j in range(n + 1):
        if not active[j]:
            continue
        a = abs(q[j])
        gp = 0.0
        if cs[j] < a < c2[j]:
            w = c2[j] - a
            gp = us[j] * (c2[j] - cs[j]) / (w * w)
        k = (h / m[j - 1] if j > 0 else 0.0) + (h / m[j] if j < n else 0.0)
        worst = max(worst, abs(f[j]) / (TOL * _scale(j, y, v, c2, m, h)
                                        + FORCE_ROUNDING * c2[j] * (gp + k)))
    return worst


@jit
def _residual(q, y, m, cs, c2, us, h, active, v, f):
    """Velocities ``v(q)`` and the residual ``f = g(q) - s(q)`` (0 where inactive)."""
    n = y.shape[0]
    for i in range(n):
        v[i] = y[i] + h / m[i] * (q[i + 1] - q[i])
    for j in range(n + 1):
        if not active[j]:
            f[j] = 0.0
            continue
        f[j] = _slip(q[j], cs[j], c2[j], us[j]) - _across(v, j)


@jit
def mui_step(y, m, cs, c2, us, h, rough_a, rough_b, q, v, work):
    """Solve one step: ``y`` the free velocities (``v_old + h g cos(tilt)``), ``m``
    masses, per interface ``cs = mu_s P``, ``c2 = mu_2 P``, ``us = i_0 sqrt(P / rho)``.
    ``q`` (length N+1) is the start (the last step's forces) and receives the forces;
    ``v`` receives the velocities. ``work``: an (8, N+1) array. Returns the Newton
    iterations used, or -1 if ``MAX_ITER`` were not enough."""
    n = y.shape[0]
    active = work[0]
    f = work[1]
    d = work[2]
    diag = work[3]
    sub = work[4]
    qt = work[5]
    ft = work[6]
    vt = work[7, :n]
    for j in range(n + 1):
        on = c2[j] > cs[j] and c2[j] > 0.0
        if j == 0:
            on = on and rough_a
        elif j == n:
            on = on and rough_b
        active[j] = 1.0 if on else 0.0
        if not on:
            q[j] = 0.0
            continue
        if q[j] == 0.0:
            # no previous force (a member's first step): the static bound in the direction
            # of the free slip, where the constant-friction step would put it
            free = _across(y, j)
            q[j] = cs[j] if free > 0.0 else -cs[j] if free < 0.0 else 0.0
        lim = c2[j] * (1.0 - 1e-9)  # a start strictly inside the box
        q[j] = min(max(q[j], -lim), lim)
    it = 0
    _residual(q, y, m, cs, c2, us, h, active, v, f)
    while _unsolved(q, f, y, v, m, cs, c2, us, h, active) > 1.0:
        if it >= MAX_ITER:
            return -1
        it += 1
        # the Hessian: diag(g') + h D M^-1 D^T over the active interfaces
        for j in range(n + 1):
            if not active[j]:
                diag[j] = 1.0
                sub[j] = 0.0
                d[j] = 0.0
                continue
            a = abs(q[j])
            gp = 0.0
            if a > cs[j]:
                w = c2[j] - a
                gp = us[j] * (c2[j] - cs[j]) / (w * w)
            k = 0.0
            if j > 0:
                k += h / m[j - 1]
            if j < n:
                k += h / m[j]
            # between two rough plates the forces of a fully stuck stack are determined
            # only up to a common shift (h D M^-1 D^T has the null vector 1, and the
            # residual has no component along it): a tiny diagonal keeps the solve regular
            diag[j] = max(gp, 1e-12 * k) + k
            # coupling to interface j - 1 (through layer j - 1)
            sub[j] = -h / m[j - 1] if (j > 0 and active[j - 1]) else 0.0
            d[j] = -f[j]
        # Thomas: symmetric tridiagonal, sub[j] couples j-1 and j
        for j in range(1, n + 1):
            if sub[j] != 0.0:
                r = sub[j] / diag[j - 1]
                diag[j] -= r * sub[j]
                d[j] -= r * d[j - 1]
        d[n] /= diag[n]
        for j in range(n - 1, -1, -1):
            d[j] = (d[j] - sub[j + 1] * d[j + 1]) / diag[j]
        # backtracking line search on E, staying inside the box
        slope = 0.0
        for j in range(n + 1):
            slope += f[j] * d[j]
        now = _unsolved(q, f, y, v, m, cs, c2, us, h, active)
        noise = 0.0
        for i in range(n):
            noise += m[i] * v[i] * v[i]
        noise *= 1e-14 / h
        t = 1.0
        for _ in range(80):
            de = _energy_change(q, d, t, v, m, cs, c2, us, h, active)
            if de <= 1e-4 * t * slope:
                break
            # across a kink of the slip law, or where E's changes are down to its rounding,
            # a step that leaves E unchanged to rounding and brings the equations closer
            # to solved is taken (it cannot cycle: each such step lowers that measure)
            if de <= noise:
                for j in range(n + 1):
                    qt[j] = q[j] + t * d[j]
                _residual(qt, y, m, cs, c2, us, h, active, vt, ft)
                if _unsolved(qt, ft, y, vt, m, cs, c2, us, h, active) < now:
                    break
            t *= 0.5
        for j in range(n + 1):
            q[j] += t * d[j]
        _residual(q, y, m, cs, c2, us, h, active, v, f)
    # exact plugs: a cluster of stuck interfaces moves with its momentum-weighted velocity
    # (zero where a stuck rough plate holds it)
    start = 0
    while start < n:
        end = start
        while end + 1 < n and _stuck(q, end + 1, cs, c2, us, active, y, v, m, h):
            end += 1
        held = (start == 0 and rough_a and _stuck(q, 0, cs, c2, us, active, y, v, m, h)) or \
               (end == n - 1 and rough_b and _stuck(q, n, cs, c2, us, active, y, v, m, h))
        mom = 0.0
        mass = 0.0
        for i in range(start, end + 1):
            mom += m[i] * y[i]
            mass += m[i]
        vel = 0.0 if held else (mom + h * (q[end + 1] - q[start])) / mass
        for i in range(start, end + 1):
            v[i] = vel
        start = end + 1
    return it


@jit_inline
def _stuck(q, j, cs, c2, us, active, y, v, m, h):
    """Interface ``j`` carries two equal velocities: inactive interfaces never (they are
    frictionless), active ones while the slip its force drives is within the solve
    tolerance (:data:`TOL` of the interface's velocity scale)."""
    if not active[j]:
        return False
    return abs(_slip(q[j], cs[j], c2[j], us[j])) <= TOL * _scale(j, y, v, c2, m, h)
