"""Forces inside clusters and the static checks of the exact solver (numba).

Layout and conventions as in :mod:`._kernel`: cluster ``[a..b]``,
interface ``k`` between layers ``k-1`` and ``k`` (0-based), ``q_k`` the force
of the B side on the A side, ``cd = mu_d P`` and ``cs = mu_s P`` per interface.
Body forces are ``m g cos(tilt)``, so inside a cluster ``q_k`` is linear in the
mass ``M_{a..k-1}`` on its A side.
"""

import numpy as np

from ...jit import jit, jit_inline
from ._layout import C_STUCK_A, C_STUCK_B, F_M, I_S

RULE_RATIO, RULE_SHALLOWEST = 0, 1

STICK_TOL = 1e-12  # relative slack of the static bound, docs/model.md (exact dynamics)
TIE_TOL = 1e-9  # relative tie in the ratio onset rule
ROUND_TOL = 1e-13  # absolute slack, relative to the forces acting on a cluster


@jit_inline
def cap(c, k):
    """``c[k]`` of a capacity per interface (``cd`` or ``cs``), which the front end
    passes as one value where it is uniform (:func:`dvf.solvers.event.capacity`): 8 bytes
    a layer less for each."""
    return c[min(k, c.shape[0] - 1)]


@jit_inline
def stuck(a, b, n, ctr):
    """Whether cluster ``[a..b]`` is held by plate A / plate B."""
    return (a == 0 and ctr[C_STUCK_A] == 1), (b == n - 1 and ctr[C_STUCK_B] == 1)


@jit
def hold_both(m, gz, cs):
    """Plate-A hold ``q_0`` of a stack stuck to both plates.

    The split of the load between the plates is not decided by the model; we
    take the minimax choice (the smallest worst ratio ``|q_k|/(mu_s P)_k``),
    which is consistent whenever any choice is. ``q_k = q_0 - gz*M_{<k}``.
    """
    n = m.shape[0]
    lo_h = -np.inf
    hi_h = np.inf
    smin = 0.0
    smax = 0.0
    acc = 0.0
    for k in range(n + 1):
        if k > 0:
            acc += m[k - 1] * gz
        smin = min(smin, acc)
        smax = max(smax, acc)
        if cap(cs, k) <= 0.0:
            lo_h = max(lo_h, acc)
            hi_h = min(hi_h, acc)
    if lo_h > -np.inf:
        return 0.5 * (lo_h + hi_h)
    qmid = 0.5 * (smin + smax)
    r_hi = 0.0
    acc = 0.0
    for k in range(n + 1):
        if k > 0:
            acc += m[k - 1] * gz
        r_hi = max(r_hi, abs(qmid - acc) / cap(cs, k))
    r_lo = 0.0
    for _ in range(80):
        r = 0.5 * (r_lo + r_hi)
        lo, hi = _holds_within(m, gz, cs, r)
        if lo <= hi:
            r_hi = r
        else:
            r_lo = r
        if r_hi - r_lo <= 1e-15 * r_hi:
            break
    lo, hi = _holds_within(m, gz, cs, r_hi)
    if lo > hi:
        return qmid
    return 0.5 * (lo + hi)


@jit_inline
def _holds_within(m, gz, cs, r):
    """Interval of plate-A holds ``q_0`` keeping every ``|q_k| <= r * cs[k]`` (empty if lo > hi)."""
    lo = -np.inf
    hi = np.inf
    acc = 0.0
    for k in range(m.shape[0] + 1):
        if k > 0:
            acc += m[k - 1] * gz
        lo = max(lo, acc - r * cap(cs, k))
        hi = min(hi, acc + r * cap(cs, k))
    return lo, hi


@jit
def force_line(a, b, n, model, F, I, ctr):
    """Forces inside cluster ``[a..b]`` as ``q_k = base + slope * M_{a..k-1}``;
    ``model = (m, gz, cd, cs)`` (see :func:`dvf.solvers.event._run.run_batch`)."""
    m, gz, cd, cs = model
    sa, sb = stuck(a, b, n, ctr)
    qL = cap(cd, a) * I[I_S, a]
    qR = cap(cd, b + 1) * I[I_S, b + 1]
    if sa and sb:
        return hold_both(m, gz, cs), -gz
    if sa:
        return F[F_M, a] * gz + qR, -gz
    if sb:
        return qL, -gz
    return qL, (qR - qL) / F[F_M, a]


@jit_inline
def _next_check(k, a, b, internal, mk, m, F):
    """Next interface of ``[a..b]`` to check after ``k`` and the mass ``M_{a..k-1}`` there.

    With ``internal`` every interface ``a..b+1``; otherwise only the two
    boundary interfaces (the O(1) path of merge-only scenes).
    """
    if internal:
        if k <= b:
            return k + 1, mk + m[k]
        return b + 2, mk
    if k == a:
        return b + 1, F[F_M, a]
    return b + 2, mk


@jit
def check_cluster(a, b, n, model, F, I, ctr, internal, rule):
    """Overloaded interfaces of cluster ``[a..b]``.

    Returns ``(n_over, k, q_k, worst)``: how many interfaces exceed their static
    bound, the one the onset rule picks, its force, and the worst ratio
    ``(|q| - slack)/(mu_s P)`` among the checked interfaces, where the slack is
    ``ROUND_TOL`` times the forces that enter ``q``. Internal interfaces are
    checked only with ``internal``; plate interfaces only where stuck.
    """
    m, gz, cd, cs = model
    sa, sb = stuck(a, b, n, ctr)
    base, slope = force_line(a, b, n, model, F, I, ctr)
    # rounding slack: the size of the forces that enter q_k (gravity only when held)
    tol = ROUND_TOL * (abs(cap(cd, a)) + abs(cap(cd, b + 1)) + abs(base)
                       + abs(slope) * F[F_M, a])
    n_over = 0
    k_first = -1
    q_first = 0.0
    rmax = 0.0
    worst = 0.0
    for sweep in range(2):
        k = a
        mk = 0.0
        while k <= b + 1:
            if (k == a and not sa) or (k == b + 1 and not sb):
                k, mk = _next_check(k, a, b, internal, mk, m, F)
                continue
            q = base + slope * mk
            aq = abs(q)
            bound = cap(cs, k)
            if bound > 0.0:
                r = max(aq - tol, 0.0) / bound
            elif aq > tol:
                r = np.inf
            else:
                r = 0.0
            if aq > bound * (1.0 + STICK_TOL) + tol:
                if sweep == 0:
                    n_over += 1
                    if k_first < 0:
                        k_first = k
                        q_first = q
                    rmax = max(rmax, r)
                elif r >= rmax * (1.0 - TIE_TOL):
                    return n_over, k, q, worst
            if sweep == 0:
                worst = max(worst, r)
            k, mk = _next_check(k, a, b, internal, mk, m, F)
        if n_over <= 1 or rule != RULE_RATIO:
            break
    if n_over == 0:
        return 0, -1, 0.0, worst
    return n_over, k_first, q_first, worst
