"""Compiled core of the exact event-driven solver (``docs/model.md``, exact dynamics).

Pure numba functions over preallocated arrays (layout in :mod:`._layout`);
forces inside clusters and the static checks are in :mod:`._forces`,
observables and the batch driver in :mod:`._run`, the Python front
end is :mod:`dvf.solvers.event`.

The physics travels as ``model = (m, gz, cd, cs)`` and the event log as
``log = (log_t, log_i)``; the member being run is ``ctr[C_ROW]``.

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

from ._forces import cap, check_cluster, stuck
from ._heap import heap_clear, heap_fill, heap_remove, heap_set, key_bits
from ._layout import (C_AMBIG, C_BUDGET, C_CLUSTERS, C_EVENTS, C_LAST, C_LOGN, C_PLUGMAP,
                      C_PLUGS, C_ROW, C_STUCK_A, C_STUCK_B, F_A, F_HKEY, F_M, F_T0, F_TSPLIT,
                      F_V, I_CEND, I_CSTART, I_JOINS, I_S, I_STACK)
from ...jit import jit, jit_inline, unmanaged

MERGE, CROSS, SPLIT, STICK, RELEASE = 0, 1, 2, 3, 4
EVENT_KINDS = ("merge", "cross", "split", "stick", "release")
#: layers a split check scans for the cost of one event (a kernel call's budget is in events)
SCAN_PER_EVENT = 64

# integer options
O_ROUGH_A, O_ROUGH_B, O_SPLITS, O_RULE, O_VEL, O_EVENTS, O_FORCES = 0, 1, 2, 3, 4, 5, 6
O_DIAG, O_MAX_EVENTS, O_PIPE = 7, 8, 9
N_OPT = 10
#: ``opt[O_SPLITS]``: the merge-only path; the full path (meetings of one instant joined
#: together, every cluster's internal interfaces checked for a split); or the full path
#: with those internal checks left out, for scenes whose clusters are proved never to
#: split inside (docs/model.md: a pipe of uniform shells), where they would find nothing:
#: the same results as the full path, bit for bit, without its scans
MERGE_ONLY, FULL, FULL_UNSCANNED = 0, 1, 2

MEET_TOL = 1e-12  # relative velocity agreement of boundaries joined at one instant


@jit_inline
def vel(F, a, t):
    """Velocity at time ``t`` of the cluster starting at layer ``a``."""
    return F[F_V, a] + F[F_A, a] * (t - F[F_T0, a])


@jit_inline
def _accel(a, b, n, gz, cd, F, I, ctr):
    sa, sb = stuck(a, b, n, ctr)
    if sa or sb:
        return 0.0
    return gz + (cap(cd, b + 1) * I[I_S, b + 1] - cap(cd, a) * I[I_S, a]) / F[F_M, a]


@jit_inline
def mark_plug(ctr, a, plug):
    """Set bit ``a`` of the plug bitmap if ``plug`` (a cluster of 2 layers or more starts
    at ``a``), else clear it."""
    w = C_PLUGMAP + (a >> 6)
    bit = np.int64(1) << (a & 63)
    if plug:
        ctr[w] |= bit
    else:
        ctr[w] &= ~bit


@jit_inline
def log_event(log, ctr, opt, t, kind, j):
    """Count an event and, if the log is kept, append it (capacity checked by the caller)."""
    ctr[C_EVENTS] += 1
    if opt[O_EVENTS] == 0:
        return
    log_t, log_i = log
    i = ctr[C_LOGN]
    log_t[i] = t
    log_i[i, 0] = kind
    log_i[i, 1] = j
    log_i[i, 2] = ctr[C_ROW]
    ctr[C_LOGN] = i + 1


@jit
def consolidate(a0, t, njoin, model, opt, F, I, ctr, log):
    """Apply the onset rule to cluster ``a0`` until every part is consistent.

    The first ``njoin`` entries of ``I[I_JOINS]`` are the interfaces joined at
    this instant; one of them giving way again is logged as a cross. Logs at
    most ``N + 1`` events (every split creates a cluster, each plate releases
    at most once).
    """
    m = model[0]
    n = m.shape[0]
    path = opt[O_SPLITS]
    top = 1
    I[I_STACK, 0] = a0
    while top > 0:
        top -= 1
        a = I[I_STACK, top]
        b = I[I_CEND, a]
        sa, sb = stuck(a, b, n, ctr)
        # without internal scans a cluster a plate holds is scanned all the same: when the
        # hold fails, interfaces inside may be over their bounds too (below the plate's
        # ratio), and the rule weighs them, and counts an ambiguous onset, as the full
        # path does
        internal = path == FULL or (path == FULL_UNSCANNED and (sa or sb))
        if not (sa or sb or (internal and b > a)):
            continue
        n_over, k, q, _ = check_cluster(np.int64(a), np.int64(b), n, model, F, I, ctr, internal,
                                          opt[O_RULE])
        # the check scanned the cluster: its layers, SCAN_PER_EVENT to an event, are spent
        # from the call's budget, so that a call of large clusters still ends in time
        ctr[C_BUDGET] -= (b - a) // SCAN_PER_EVENT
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
            mark_plug(ctr, a, k - a >= 2)
            mark_plug(ctr, k, b - k + 1 >= 2)
            I[I_STACK, top] = a
            I[I_STACK, top + 1] = k
            top += 2
        if kind == SPLIT:
            for i in range(njoin):
                if I[I_JOINS, i] == k:
                    kind = CROSS  # joined at this instant and gives way at once: they pass
        log_event(log, ctr, opt, t, kind, k)


@jit_inline
def _gap(j, t, n, F, I):
    """Closing state of boundary ``j`` at time ``t``: ``(x, y, speed)``.

    ``x`` and ``y`` are the velocity and acceleration gaps in the sliding direction
    ``S[j]`` (they meet when ``x`` reaches 0 with ``y < 0``); ``speed`` is
    ``|v_left| + |v_right|``, a plate counting as at rest.
    """
    if j == 0:
        vl = 0.0
        vr = vel(F, 0, t)
        da = F[F_A, 0]
    elif j == n:
        L = I[I_CSTART, n - 1]
        vl = vel(F, L, t)
        vr = 0.0
        da = -F[F_A, L]
    else:
        L = I[I_CSTART, j - 1]
        vl = vel(F, L, t)
        vr = vel(F, j, t)
        da = F[F_A, j] - F[F_A, L]
    return I[I_S, j] * (vr - vl), I[I_S, j] * da, abs(vl) + abs(vr)


@jit_inline
def _event_time(j, t, n, F, I):
    """Absolute time of the next meeting at boundary interface ``j`` (inf if none)."""
    x, y, _ = _gap(j, t, n, F, I)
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
def _set_accels(a0, b0, n, gz, cd, F, I, ctr):
    """Accelerations of the clusters starting in ``[a0..b0]``."""
    a = a0
    while a <= b0:
        b = I[I_CEND, a]
        F[F_A, a] = _accel(a, b, n, gz, cd, F, I, ctr)
        a = b + 1


@jit_inline
def _plate_active(j, n, opt, ctr):
    """Whether boundary ``j`` can have a meeting: always inside, at a plate only if it is
    rough and not holding the cluster already."""
    if j == 0:
        return opt[O_ROUGH_A] == 1 and ctr[C_STUCK_A] == 0
    if j == n:
        return opt[O_ROUGH_B] == 1 and ctr[C_STUCK_B] == 0
    return True


@jit_inline
def refresh(a0, b0, t, n, gz, cd, opt, F, I, ctr):
    """New accelerations in ``[a0..b0]`` and new event times on its boundaries."""
    _set_accels(a0, b0, n, gz, cd, F, I, ctr)
    j = a0
    while True:
        te = _event_time(j, t, n, F, I) if _plate_active(j, n, opt, ctr) else np.inf
        if te < np.inf:
            heap_set(F, I, ctr, j, te)
        else:
            heap_remove(F, I, ctr, j)
        if j > b0:
            break
        j = I[I_CEND, j] + 1


@jit
def init_state(v0, model, opt, F, I, ctr, log):
    """Clusters of equal initial velocity, their consistent forces, the first event times."""
    m, gz, cd, cs = model
    v0, m, cd, cs, opt = unmanaged(v0), unmanaged(m), unmanaged(cd), unmanaged(cs), unmanaged(opt)
    F, I, ctr = unmanaged(F), unmanaged(I), unmanaged(ctr)
    model = (m, gz, cd, cs)
    log = (unmanaged(log[0]), unmanaged(log[1]))
    n = m.shape[0]
    ctr[C_CLUSTERS] = 0
    ctr[C_PLUGS] = 0
    ctr[C_AMBIG] = 0
    ctr[C_EVENTS] = 0
    ctr[C_STUCK_A] = 0
    ctr[C_STUCK_B] = 0
    heap_clear(F, I, ctr, n)
    for w in range(n // 64 + 1):
        ctr[C_PLUGMAP + w] = 0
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
            mark_plug(ctr, i, True)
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
    if opt[O_SPLITS] != MERGE_ONLY or ctr[C_STUCK_A] == 1 or ctr[C_STUCK_B] == 1:
        a = 0
        while a < n:
            b = I[I_CEND, a]
            consolidate(np.int64(a), 0.0, np.int64(0), model, opt, F, I, ctr, log)
            njoin = rejoin(np.int64(a), np.int64(b), 0.0, np.int64(0), model, opt, F, I, ctr, log)
            for i in range(njoin):
                k = I[I_JOINS, i]
                twice = False
                for i2 in range(i + 1, njoin):
                    if I[I_JOINS, i2] == k:
                        twice = True
                if twice:
                    continue
                if k == 0 or k == n:
                    if ctr[C_STUCK_A if k == 0 else C_STUCK_B] == 1:
                        log_event(log, ctr, opt, 0.0, STICK, k)
                elif I[I_CEND, k] == -1:
                    log_event(log, ctr, opt, 0.0, MERGE, k)
            a = b + 1
    # accelerations and first meeting times, in one pass from plate A: the meeting at a
    # cluster's left boundary needs its own acceleration and its left neighbour's, set
    # just before; the queue is then built relative to the earliest of them (a radix
    # heap filled relative to 0 would redistribute them all at the first pop). Every
    # other F[F_HKEY] is still inf from heap_clear.
    t_first = np.inf
    a = 0
    while a < n:
        b = I[I_CEND, a]
        F[F_A, a] = _accel(a, b, n, gz, cd, F, I, ctr)
        te = _event_time(a, 0.0, n, F, I) if _plate_active(a, n, opt, ctr) else np.inf
        F[F_HKEY, a] = te
        t_first = min(t_first, te)
        a = b + 1
    te = _event_time(n, 0.0, n, F, I) if _plate_active(n, n, opt, ctr) else np.inf
    F[F_HKEY, n] = te
    t_first = min(t_first, te)
    if t_first < np.inf:
        ctr[C_LAST] = key_bits(t_first)
    heap_fill(F, I, ctr, n)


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
    mark_plug(ctr, L, True)
    mark_plug(ctr, j, False)
    return L


@jit_inline
def _meets_now(j, t, n, opt, F, I, ctr):
    """Whether boundary ``j`` closes at time ``t``: the two sides have the same velocity
    (to 1e-12 relative) and are not moving apart. Accelerations must be current.
    """
    if not _plate_active(j, n, opt, ctr):
        return False
    x, y, speed = _gap(j, t, n, F, I)
    return x <= MEET_TOL * speed and y <= 0.0 and F[F_TSPLIT, j] != t


@jit
def rejoin(a0, b0, t, njoin, model, opt, F, I, ctr, log):
    """Undo splits and releases of this instant whose two sides would at once move
    together again.

    The onset rule frees one interface at a time; when a plate hold fails at the
    same instant, the parts of an earlier split can end up accelerating towards
    each other, or a plate that let go of a cluster now too heavy for it may be
    left with a part it can hold, so that friction at that boundary would push the
    faster side (it would gain energy). Such a boundary is joined (or stuck)
    again and the onset rule rerun on the merged cluster. Every join is added to
    ``I[I_JOINS]`` (so giving way again is a cross); an interface joins at most
    twice per instant and the list holds at most N + 1 entries, so this ends.
    Returns the new ``njoin``.
    """
    m, gz, cd, cs = model
    n = m.shape[0]
    while True:
        _set_accels(a0, b0, n, gz, cd, F, I, ctr)
        # boundaries of the range: a plate that let go at this instant too (the cluster
        # it could not hold may have lost layers since), and the internal ones
        k = a0 if a0 == 0 else I[I_CEND, a0] + 1
        last = b0 + 1 if b0 == n - 1 else b0
        found = -1
        while k <= last:
            if F[F_TSPLIT, k] == t and _plate_active(k, n, opt, ctr) and njoin <= n:
                times = 0
                for i in range(njoin):
                    if I[I_JOINS, i] == k:
                        times += 1
                if times < 2:  # joined at most twice per instant: the loop ends
                    x, y, speed = _gap(k, t, n, F, I)
                    if x <= MEET_TOL * speed and y < 0.0:
                        found = k
                        break
            k = I[I_CEND, a0] + 1 if k == 0 else (n + 1 if k == n else I[I_CEND, k] + 1)
        if found < 0:
            return njoin
        a = _join(found, t, n, F, I, ctr)
        I[I_JOINS, njoin] = found
        njoin += 1
        consolidate(np.int64(a), t, np.int64(njoin), model, opt, F, I, ctr, log)


@jit_inline
def process(j, t, model, opt, F, I, ctr, log):
    """Resolve the meeting at boundary interface ``j`` at time ``t``.

    Boundaries of the growing cluster that close at the same instant (same
    velocity to 1e-12 relative, not moving apart) are joined first, a plug
    coming to rest against a plate and a neighbour at once, say; then the onset
    rule runs once on the result. Resolving them one at a time would let
    dynamic friction act for an instant at interfaces with no relative velocity.
    """
    m, gz, cd, cs = model
    n = m.shape[0]
    heap_remove(F, I, ctr, j)
    a = _join(j, t, n, F, I, ctr)
    I[I_JOINS, 0] = j
    njoin = 1
    # (merge-only scenes check nothing unless a plate is involved, and merges at one
    # instant commute there up to rounding, so the search is skipped: 15% faster)
    while opt[O_SPLITS] != MERGE_ONLY or a == 0 or I[I_CEND, a] == n - 1:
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
    # without internal scans, a cluster away from the plates has nothing to check or
    # rejoin (no split happens inside, so none at this instant): refresh below sets
    # its accelerations as rejoin would have
    path = opt[O_SPLITS]
    if path == FULL or sa or sb or (path == FULL_UNSCANNED and (a == 0 or b == n - 1)):
        consolidate(np.int64(a), t, np.int64(njoin), model, opt, F, I, ctr, log)
        njoin = rejoin(np.int64(a), np.int64(b), t, np.int64(njoin), model, opt, F, I, ctr, log)
    for i in range(njoin):
        k = I[I_JOINS, i]
        later = False  # an interface joined twice at this instant is logged once
        for i2 in range(i + 1, njoin):
            if I[I_JOINS, i2] == k:
                later = True
        if later:
            continue
        if k == 0:
            if ctr[C_STUCK_A] == 1:
                log_event(log, ctr, opt, t, STICK, k)
        elif k == n:
            if ctr[C_STUCK_B] == 1:
                log_event(log, ctr, opt, t, STICK, k)
        elif I[I_CEND, k] == -1:
            log_event(log, ctr, opt, t, MERGE, k)
    refresh(a, b, t, n, gz, cd, opt, F, I, ctr)
