"""Compiled core of the exact event-driven solver (physics.md section 3).

Pure numba functions over preallocated arrays (layout in :mod:`._layout`);
observables and the batch driver are in :mod:`._event_run`, the Python front
end is :mod:`dvf.solvers.event`.

Indexing (0-based): layers ``0..N-1``; interface ``j`` (``0..N``) lies between
layer ``j-1`` and layer ``j``, so interface 0 touches plate A and interface N
touches plate B. A cluster ``[a..b]`` has left interface ``a`` and right
interface ``b+1``; its internal interfaces are ``a+1..b``.

``S[j]`` is the sliding direction at a boundary interface,
``sign(v_right - v_left)``, kept when the two sides have just become equal; the
friction force there is ``q_j = cd[j] * S[j]`` with ``cd = mu_d * P``.

Force convention: ``q_j`` is the force that the B side of interface ``j``
exerts on its A side, so layer ``i`` obeys ``m dv/dt = f + q_{i+1} - q_i``.
"""

import numpy as np

from ._heap import heap_clear, heap_remove, heap_set
from ._layout import (C_AMBIG, C_CLUSTERS, C_EVENTS, C_HSIZE, C_LOGN, C_PLUGS, C_STUCK_A,
                      C_STUCK_B, F_A, F_HKEY, F_M, F_T0, F_TSPLIT, F_V, I_CEND, I_CSTART,
                      I_HPOS, I_JOINS, I_S, I_STACK,
                      jit, jit_inline, unmanaged)

MERGE, CROSS, SPLIT, STICK, RELEASE = 0, 1, 2, 3, 4
EVENT_KINDS = ("merge", "cross", "split", "stick", "release")

# integer options
O_ROUGH_A, O_ROUGH_B, O_SPLITS, O_RULE, O_VEL, O_EVENTS, O_FORCES = 0, 1, 2, 3, 4, 5, 6
O_DIAG, O_MAX_EVENTS = 7, 8
N_OPT = 9

RULE_RATIO, RULE_SHALLOWEST = 0, 1

STICK_TOL = 1e-12  # relative slack of the static bound, physics.md section 3
TIE_TOL = 1e-9  # relative tie in the ratio onset rule
ROUND_TOL = 1e-13  # absolute slack, relative to the forces acting on a cluster
MEET_TOL = 1e-12  # relative velocity agreement of boundaries joined at one instant


@jit_inline
def vel(F, a, t):
    """Velocity at time ``t`` of the cluster starting at layer ``a``."""
    return F[F_V, a] + F[F_A, a] * (t - F[F_T0, a])


@jit_inline
def stuck(a, b, n, ctr):
    """Whether cluster ``[a..b]`` is held by plate A / plate B."""
    return (a == 0 and ctr[C_STUCK_A] == 1), (b == n - 1 and ctr[C_STUCK_B] == 1)


@jit_inline
def _accel(a, b, n, gz, cd, F, I, ctr):
    sa, sb = stuck(a, b, n, ctr)
    if sa or sb:
        return 0.0
    return gz + (cd[b + 1] * I[I_S, b + 1] - cd[a] * I[I_S, a]) / F[F_M, a]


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
        if cs[k] <= 0.0:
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
        r_hi = max(r_hi, abs(qmid - acc) / cs[k])
    r_lo = 0.0
    for _ in range(80):
        r = 0.5 * (r_lo + r_hi)
        lo = -np.inf
        hi = np.inf
        acc = 0.0
        for k in range(n + 1):
            if k > 0:
                acc += m[k - 1] * gz
            lo = max(lo, acc - r * cs[k])
            hi = min(hi, acc + r * cs[k])
        if lo <= hi:
            r_hi = r
        else:
            r_lo = r
        if r_hi - r_lo <= 1e-15 * r_hi:
            break
    lo = -np.inf
    hi = np.inf
    acc = 0.0
    for k in range(n + 1):
        if k > 0:
            acc += m[k - 1] * gz
        lo = max(lo, acc - r_hi * cs[k])
        hi = min(hi, acc + r_hi * cs[k])
    if lo > hi:
        return qmid
    return 0.5 * (lo + hi)


@jit
def force_line(a, b, n, m, gz, cd, cs, F, I, ctr):
    """Forces inside cluster ``[a..b]`` as ``q_k = base + slope * M_{a..k-1}``."""
    sa, sb = stuck(a, b, n, ctr)
    qL = cd[a] * I[I_S, a]
    qR = cd[b + 1] * I[I_S, b + 1]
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
def check_cluster(a, b, n, m, gz, cd, cs, F, I, ctr, internal, rule):
    """Overloaded interfaces of cluster ``[a..b]``.

    Returns ``(n_over, k, q_k, worst)``: how many interfaces exceed their static
    bound, the one the onset rule picks, its force, and the worst ratio
    ``(|q| - slack)/(mu_s P)`` among the checked interfaces, where the slack is
    ``ROUND_TOL`` times the forces that enter ``q``. Internal interfaces are
    checked only with ``internal``; plate interfaces only where stuck.
    """
    sa, sb = stuck(a, b, n, ctr)
    base, slope = force_line(a, b, n, m, gz, cd, cs, F, I, ctr)
    # rounding slack: the size of the forces that enter q_k (gravity only when held)
    tol = ROUND_TOL * (abs(cd[a]) + abs(cd[b + 1]) + abs(base) + abs(slope) * F[F_M, a])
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
            bound = cs[k]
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


@jit_inline
def log_event(log_t, log_i, ctr, opt, t, kind, j, member):
    """Count an event and, if the log is kept, append it (capacity checked by the caller)."""
    ctr[C_EVENTS] += 1
    if opt[O_EVENTS] == 0:
        return
    i = ctr[C_LOGN]
    log_t[i] = t
    log_i[i, 0] = kind
    log_i[i, 1] = j
    log_i[i, 2] = member
    ctr[C_LOGN] = i + 1


@jit
def consolidate(a0, t, njoin, member, m, gz, cd, cs, opt, F, I, ctr, log_t, log_i):
    """Apply the onset rule to cluster ``a0`` until every part is consistent.

    The first ``njoin`` entries of ``I[I_JOINS]`` are the interfaces joined at
    this instant; one of them giving way again is logged as a cross. Logs at
    most ``N + 1`` events (every split creates a cluster, each plate releases
    at most once).
    """
    n = m.shape[0]
    internal = opt[O_SPLITS] == 1
    top = 1
    I[I_STACK, 0] = a0
    while top > 0:
        top -= 1
        a = I[I_STACK, top]
        b = I[I_CEND, a]
        sa, sb = stuck(a, b, n, ctr)
        if not (sa or sb or (internal and b > a)):
            continue
        n_over, k, q, _ = check_cluster(a, b, n, m, gz, cd, cs, F, I, ctr, internal, opt[O_RULE])
        if n_over == 0:
            continue
        if n_over > 1:
            ctr[C_AMBIG] += 1
        I[I_S, k] = 1 if q > 0.0 else -1
        F[F_TSPLIT, k] = t
        if k == 0 or k == n:
            kind = RELEASE
            if k == 0:
                ctr[C_STUCK_A] = 0
            else:
                ctr[C_STUCK_B] = 0
            I[I_STACK, top] = a
            top += 1
        else:
            kind = SPLIT
            ml = 0.0
            for i in range(a, k):
                ml += m[i]
            mr = 0.0
            for i in range(k, b + 1):
                mr += m[i]
            size = b - a + 1
            I[I_CEND, a] = k - 1
            I[I_CSTART, k - 1] = a
            I[I_CEND, k] = b
            I[I_CSTART, b] = k
            F[F_M, a] = ml
            F[F_M, k] = mr
            F[F_V, k] = F[F_V, a]
            F[F_T0, k] = F[F_T0, a]
            ctr[C_CLUSTERS] += 1
            ctr[C_PLUGS] += (k - a >= 2) + (b - k + 1 >= 2) - (size >= 2)
            I[I_STACK, top] = a
            I[I_STACK, top + 1] = k
            top += 2
        if kind == SPLIT:
            for i in range(njoin):
                if I[I_JOINS, i] == k:
                    kind = CROSS  # joined at this instant and gives way at once: they pass
        log_event(log_t, log_i, ctr, opt, t, kind, k, member)


@jit_inline
def _event_time(j, t, n, F, I):
    """Absolute time of the next meeting at boundary interface ``j`` (inf if none)."""
    if j == 0:
        dv = vel(F, 0, t)
        da = F[F_A, 0]
    elif j == n:
        L = I[I_CSTART, n - 1]
        dv = -vel(F, L, t)
        da = -F[F_A, L]
    else:
        L = I[I_CSTART, j - 1]
        dv = vel(F, j, t) - vel(F, L, t)
        da = F[F_A, j] - F[F_A, L]
    x = I[I_S, j] * dv
    y = I[I_S, j] * da
    if y < 0.0:
        if x <= 0.0 and F[F_TSPLIT, j] == t:
            return np.inf  # parts that rounding makes approach right after a split
        return t + max(x, 0.0) / (-y)
    if y == 0.0 and x <= 0.0:
        # crossed by rounding, or moving together (equal velocities and accelerations):
        # join now, unless this interface gave way at this very instant, which would
        # merge and split the same pair forever
        return t if F[F_TSPLIT, j] != t else np.inf
    return np.inf


@jit_inline
def refresh(a0, b0, t, n, gz, cd, opt, F, I, ctr):
    """New accelerations in ``[a0..b0]`` and new event times on its boundaries."""
    a = a0
    while a <= b0:
        b = I[I_CEND, a]
        F[F_A, a] = _accel(a, b, n, gz, cd, F, I, ctr)
        a = b + 1
    j = a0
    while True:
        if j == 0:
            active = opt[O_ROUGH_A] == 1 and ctr[C_STUCK_A] == 0
        elif j == n:
            active = opt[O_ROUGH_B] == 1 and ctr[C_STUCK_B] == 0
        else:
            active = True
        te = _event_time(j, t, n, F, I) if active else np.inf
        if te < np.inf:
            heap_set(F, I, ctr, j, te)
        else:
            heap_remove(F, I, ctr, j)
        if j > b0:
            break
        j = I[I_CEND, j] + 1


@jit
def init_state(v0, member, m, gz, cd, cs, opt, F, I, ctr, log_t, log_i):
    """Clusters of equal initial velocity, their consistent forces, the first event times."""
    v0, m, cd, cs, opt = unmanaged(v0), unmanaged(m), unmanaged(cd), unmanaged(cs), unmanaged(opt)
    F, I, ctr, log_t, log_i = unmanaged(F), unmanaged(I), unmanaged(ctr), unmanaged(log_t), unmanaged(log_i)
    n = m.shape[0]
    ctr[C_CLUSTERS] = 0
    ctr[C_PLUGS] = 0
    ctr[C_AMBIG] = 0
    ctr[C_EVENTS] = 0
    ctr[C_STUCK_A] = 0
    ctr[C_STUCK_B] = 0
    heap_clear(I, ctr, n)
    for j in range(n + 1):
        I[I_CEND, j] = -1
        I[I_CSTART, j] = -1
        F[F_TSPLIT, j] = -1.0
    i = 0
    while i < n:
        j = i
        msum = m[i]
        while j + 1 < n and v0[j + 1] == v0[i]:
            j += 1
            msum += m[j]
        I[I_CEND, i] = j
        I[I_CSTART, j] = i
        F[F_V, i] = v0[i]
        F[F_T0, i] = 0.0
        F[F_M, i] = msum
        ctr[C_CLUSTERS] += 1
        if j > i:
            ctr[C_PLUGS] += 1
        if j + 1 < n:
            I[I_S, j + 1] = 1 if v0[j + 1] > v0[j] else -1
        i = j + 1
    I[I_S, 0] = 1
    I[I_S, n] = 1
    if opt[O_ROUGH_A] == 1:
        if v0[0] == 0.0:
            ctr[C_STUCK_A] = 1
        else:
            I[I_S, 0] = 1 if v0[0] > 0.0 else -1
    if opt[O_ROUGH_B] == 1:
        if v0[n - 1] == 0.0:
            ctr[C_STUCK_B] = 1
        else:
            I[I_S, n] = 1 if v0[n - 1] < 0.0 else -1
    if opt[O_SPLITS] == 1 or ctr[C_STUCK_A] == 1 or ctr[C_STUCK_B] == 1:
        a = 0
        while a < n:
            b = I[I_CEND, a]
            consolidate(a, 0.0, 0, member, m, gz, cd, cs, opt, F, I, ctr, log_t, log_i)
            a = b + 1
    refresh(0, n - 1, 0.0, n, gz, cd, opt, F, I, ctr)


@jit_inline
def _stick_span(a, b, n, opt, F, I, ctr):
    """A cluster at rest spanning the stack rests against both plates: stick to both.

    Called when ``[a..b]`` has just come to rest against one plate. Without this
    the other plate would go on pulling with dynamic friction on a cluster at
    rest, until its own (simultaneous) stick event. Returns the interface newly
    stuck, or -1.
    """
    if a != 0 or b != n - 1:
        return -1
    if ctr[C_STUCK_A] == 0 and opt[O_ROUGH_A] == 1:
        ctr[C_STUCK_A] = 1
        heap_remove(F, I, ctr, 0)
        return 0
    if ctr[C_STUCK_B] == 0 and opt[O_ROUGH_B] == 1:
        ctr[C_STUCK_B] = 1
        heap_remove(F, I, ctr, n)
        return n
    return -1


@jit_inline
def _join(j, t, n, F, I, ctr):
    """Structural part of a meeting at boundary ``j``: stick to a plate or merge a pair.

    Returns the start of the cluster that now contains interface ``j``.
    """
    if j == 0 or j == n:
        a = 0 if j == 0 else I[I_CSTART, n - 1]
        F[F_V, a] = 0.0
        F[F_T0, a] = t
        ctr[C_STUCK_A if j == 0 else C_STUCK_B] = 1
        return a
    L = I[I_CSTART, j - 1]
    bR = I[I_CEND, j]
    vl = vel(F, L, t)
    vr = vel(F, j, t)
    sa, sb = stuck(L, bR, n, ctr)
    mc = F[F_M, L] + F[F_M, j]
    F[F_V, L] = 0.0 if (sa or sb) else (F[F_M, L] * vl + F[F_M, j] * vr) / mc
    F[F_T0, L] = t
    F[F_M, L] = mc
    ctr[C_CLUSTERS] -= 1
    ctr[C_PLUGS] += 1 - (j - L >= 2) - (bR - j + 1 >= 2)
    I[I_CEND, L] = bR
    I[I_CSTART, bR] = L
    I[I_CEND, j] = -1
    I[I_CSTART, j - 1] = -1
    return L


@jit_inline
def _meets_now(j, t, n, opt, F, I, ctr):
    """Whether boundary ``j`` closes at time ``t``: the two sides have the same velocity
    (to 1e-12 relative) and are not moving apart. Accelerations must be current.
    """
    if j == 0:
        if opt[O_ROUGH_A] == 0 or ctr[C_STUCK_A] == 1:
            return False
        vl = 0.0
        vr = vel(F, 0, t)
        dv = vr
        da = F[F_A, 0]
    elif j == n:
        if opt[O_ROUGH_B] == 0 or ctr[C_STUCK_B] == 1:
            return False
        L = I[I_CSTART, n - 1]
        vl = vel(F, L, t)
        vr = 0.0
        dv = -vl
        da = -F[F_A, L]
    else:
        L = I[I_CSTART, j - 1]
        vl = vel(F, L, t)
        vr = vel(F, j, t)
        dv = vr - vl
        da = F[F_A, j] - F[F_A, L]
    x = I[I_S, j] * dv
    y = I[I_S, j] * da
    return x <= MEET_TOL * (abs(vl) + abs(vr)) and y <= 0.0 and F[F_TSPLIT, j] != t


@jit_inline
def process(j, t, member, m, gz, cd, cs, opt, F, I, ctr, log_t, log_i):
    """Resolve the meeting at boundary interface ``j`` at time ``t``.

    Boundaries of the growing cluster that close at the same instant (same
    velocity to 1e-12 relative, not moving apart) are joined first, a plug
    coming to rest against a plate and a neighbour at once, say; then the onset
    rule runs once on the result. Resolving them one at a time would let
    dynamic friction act for an instant at interfaces with no relative velocity.
    """
    n = m.shape[0]
    heap_remove(F, I, ctr, j)
    a = _join(j, t, n, F, I, ctr)
    I[I_JOINS, 0] = j
    njoin = 1
    # (merge-only scenes check nothing unless a plate is involved, and merges at one
    # instant commute there up to rounding, so the search is skipped: 15% faster)
    while opt[O_SPLITS] == 1 or a == 0 or I[I_CEND, a] == n - 1:
        b = I[I_CEND, a]
        F[F_A, a] = _accel(a, b, n, gz, cd, F, I, ctr)
        if _meets_now(a, t, n, opt, F, I, ctr):
            k = a
        elif _meets_now(b + 1, t, n, opt, F, I, ctr):
            k = b + 1
        else:
            break
        heap_remove(F, I, ctr, k)
        a = _join(k, t, n, F, I, ctr)
        I[I_JOINS, njoin] = k
        njoin += 1
    b = I[I_CEND, a]
    sa, sb = stuck(a, b, n, ctr)
    other = -1
    if sa or sb:
        other = _stick_span(a, b, n, opt, F, I, ctr)
        if other >= 0:
            I[I_JOINS, njoin] = other
            njoin += 1
    if opt[O_SPLITS] == 1 or sa or sb:
        consolidate(a, t, njoin, member, m, gz, cd, cs, opt, F, I, ctr, log_t, log_i)
    for i in range(njoin):
        k = I[I_JOINS, i]
        if k == 0:
            if ctr[C_STUCK_A] == 1:
                log_event(log_t, log_i, ctr, opt, t, STICK, k, member)
        elif k == n:
            if ctr[C_STUCK_B] == 1:
                log_event(log_t, log_i, ctr, opt, t, STICK, k, member)
        elif I[I_CEND, k] == -1:
            log_event(log_t, log_i, ctr, opt, t, MERGE, k, member)
    refresh(a, b, t, n, gz, cd, opt, F, I, ctr)
