"""Compiled kernel of the exact event-driven solver (physics.md section 3).

Everything here is a pure numba function over preallocated arrays; the Python
front end is :mod:`dvf.solvers.event`.

Indexing (0-based): layers ``0..N-1``; interface ``j`` (``0..N``) lies between
layer ``j-1`` and layer ``j``, so interface 0 touches plate A and interface N
touches plate B. A cluster ``[a..b]`` has left interface ``a`` and right
interface ``b+1``; its internal interfaces are ``a+1..b``.

State of one member:

``cend[a]`` / ``cstart[b]``
    last layer of the cluster starting at ``a`` / first layer of the cluster
    ending at ``b``; -1 where ``a`` (``b``) is not a cluster start (end).
``V, A, T0, M`` (indexed by cluster start)
    velocity at time ``T0``, constant acceleration, mass per unit area.
``s[j]``
    sliding direction at a boundary interface: ``sign(v_right - v_left)``,
    kept when the two sides have just become equal; the friction force there
    is ``q_j = cd[j] * s[j]`` with ``cd = mu_d * P``.
``ctr``
    integer counters and flags (indices ``C_*`` below).

Force convention: ``q_j`` is the force that the B side of interface ``j``
exerts on its A side, so layer ``i`` obeys ``m dv/dt = f + q_{i+1} - q_i``.
"""

import numpy as np
from numba import njit

from ._heap import heap_remove, heap_set

MERGE, CROSS, SPLIT, STICK, RELEASE = 0, 1, 2, 3, 4
EVENT_KINDS = ("merge", "cross", "split", "stick", "release")

STATUS_OK, STATUS_MAX_EVENTS = 0, 1

# integer counters
C_CLUSTERS, C_PLUGS, C_AMBIG, C_EVENTS, C_STUCK_A, C_STUCK_B = 0, 1, 2, 3, 4, 5
C_LOGN, C_STATUS, C_KOUT, C_DIAGN = 6, 7, 8, 9
N_CTR = 10
# integer options
O_ROUGH_A, O_ROUGH_B, O_SPLITS, O_RULE, O_VEL, O_EVENTS, O_FORCES = 0, 1, 2, 3, 4, 5, 6
O_DIAG, O_MAX_EVENTS = 7, 8
N_OPT = 9

RULE_RATIO, RULE_SHALLOWEST = 0, 1

STICK_TOL = 1e-12  # relative slack of the static bound, physics.md section 3
TIE_TOL = 1e-9  # relative tie in the ratio onset rule
ROUND_TOL = 1e-13  # absolute slack, relative to the forces acting on a cluster


@njit(cache=True)
def grow(arr, n):
    """``arr`` itself if index ``n`` fits, else a copy of twice the length."""
    if n < arr.shape[0]:
        return arr
    out = np.empty(max(16, 2 * arr.shape[0]), arr.dtype)
    out[: arr.shape[0]] = arr
    return out


@njit(cache=True, inline="always")
def _vel(V, A, T0, a, t):
    return V[a] + A[a] * (t - T0[a])


@njit(cache=True, inline="always")
def _stuck(a, b, n, ctr):
    return (a == 0 and ctr[C_STUCK_A] == 1), (b == n - 1 and ctr[C_STUCK_B] == 1)


@njit(cache=True, inline="always")
def _accel(a, b, n, gz, cd, s, M, ctr):
    sa, sb = _stuck(a, b, n, ctr)
    if sa or sb:
        return 0.0
    return gz + (cd[b + 1] * s[b + 1] - cd[a] * s[a]) / M[a]


@njit(cache=True)
def _hold_both(m, gz, cs):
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
    lo = qmid
    hi = qmid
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


@njit(cache=True, inline="always")
def _force_line(a, b, n, m, gz, cd, cs, s, M, ctr):
    """Forces inside cluster ``[a..b]`` as ``q_k = base + slope * M_{a..k-1}``."""
    sa, sb = _stuck(a, b, n, ctr)
    qL = cd[a] * s[a]
    qR = cd[b + 1] * s[b + 1]
    if sa and sb:
        return _hold_both(m, gz, cs), -gz
    if sa:
        return M[a] * gz + qR, -gz
    if sb:
        return qL, -gz
    return qL, (qR - qL) / M[a]


@njit(cache=True)
def _check_cluster(a, b, n, m, gz, cd, cs, s, M, ctr, internal, rule):
    """Overloaded interfaces of cluster ``[a..b]``.

    Returns ``(n_over, k, q_k, worst)``: how many interfaces exceed their static
    bound, the one the onset rule picks, its force, and the worst ratio
    ``|q|/(mu_s P)`` among the checked interfaces.
    """
    sa, sb = _stuck(a, b, n, ctr)
    base, slope = _force_line(a, b, n, m, gz, cd, cs, s, M, ctr)
    tol = ROUND_TOL * (abs(base) + abs(slope) * M[a] + abs(gz) * M[a])
    n_over = 0
    k_first = -1
    rmax = 0.0
    worst = 0.0
    mk = 0.0
    for k in range(a, b + 2):
        if k > a:
            mk += m[k - 1]
        if k == a:
            if not sa:
                continue
        elif k == b + 1:
            if not sb:
                continue
        elif not internal:
            continue
        q = base + slope * mk
        aq = abs(q)
        bound = cs[k]
        if bound > 0.0:
            r = aq / bound
        elif aq > tol:
            r = np.inf
        else:
            r = 0.0
        worst = max(worst, r)
        if aq > bound * (1.0 + STICK_TOL) + tol:
            n_over += 1
            if k_first < 0:
                k_first = k
            rmax = max(rmax, r)
    if n_over == 0:
        return 0, -1, 0.0, worst
    k_pick = k_first
    if n_over > 1 and rule == RULE_RATIO:
        mk = 0.0
        for k in range(a, b + 2):
            if k > a:
                mk += m[k - 1]
            if k == a:
                if not sa:
                    continue
            elif k == b + 1:
                if not sb:
                    continue
            elif not internal:
                continue
            q = base + slope * mk
            aq = abs(q)
            bound = cs[k]
            if aq > bound * (1.0 + STICK_TOL) + tol:
                r = aq / bound if bound > 0.0 else np.inf
                if r >= rmax * (1.0 - TIE_TOL):
                    k_pick = k
                    break
    mk = 0.0
    for i in range(a, k_pick):
        mk += m[i]
    return n_over, k_pick, base + slope * mk, worst


@njit(cache=True, inline="always")
def _log(logs_t, logs_k, logs_j, logs_m, ctr, opt, t, kind, j, member):
    ctr[C_EVENTS] += 1
    if opt[O_EVENTS] == 0:
        return logs_t, logs_k, logs_j, logs_m
    i = ctr[C_LOGN]
    logs_t = grow(logs_t, i)
    logs_k = grow(logs_k, i)
    logs_j = grow(logs_j, i)
    logs_m = grow(logs_m, i)
    logs_t[i] = t
    logs_k[i] = kind
    logs_j[i] = j
    logs_m[i] = member
    ctr[C_LOGN] = i + 1
    return logs_t, logs_k, logs_j, logs_m


@njit(cache=True)
def _consolidate(a0, join, t, member, m, gz, cd, cs, opt, st, logs):
    """Apply the onset rule to cluster ``a0`` until every part is consistent."""
    cend, cstart, V, A, T0, M, s, stack, ctr = st
    logs_t, logs_k, logs_j, logs_m = logs
    n = m.shape[0]
    internal = opt[O_SPLITS] == 1
    top = 1
    stack[0] = a0
    while top > 0:
        top -= 1
        a = stack[top]
        b = cend[a]
        sa, sb = _stuck(a, b, n, ctr)
        if not (sa or sb or (internal and b > a)):
            continue
        n_over, k, q, _ = _check_cluster(a, b, n, m, gz, cd, cs, s, M, ctr, internal, opt[O_RULE])
        if n_over == 0:
            continue
        if n_over > 1:
            ctr[C_AMBIG] += 1
        s[k] = 1 if q > 0.0 else -1
        if k == 0 or k == n:
            kind = RELEASE
            if k == 0:
                ctr[C_STUCK_A] = 0
            else:
                ctr[C_STUCK_B] = 0
            stack[top] = a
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
            cend[a] = k - 1
            cstart[k - 1] = a
            cend[k] = b
            cstart[b] = k
            M[a] = ml
            M[k] = mr
            V[k] = V[a]
            T0[k] = T0[a]
            ctr[C_CLUSTERS] += 1
            ctr[C_PLUGS] += (k - a >= 2) + (b - k + 1 >= 2) - (size >= 2)
            stack[top] = a
            stack[top + 1] = k
            top += 2
        if k == join:
            kind = CROSS
        logs_t, logs_k, logs_j, logs_m = _log(
            logs_t, logs_k, logs_j, logs_m, ctr, opt, t, kind, k, member
        )
    return logs_t, logs_k, logs_j, logs_m


@njit(cache=True, inline="always")
def _event_time(j, t, n, V, A, T0, s, cstart):
    """Absolute time of the next meeting at boundary interface ``j`` (inf if none)."""
    if j == 0:
        dv = _vel(V, A, T0, 0, t)
        da = A[0]
    elif j == n:
        L = cstart[n - 1]
        dv = -_vel(V, A, T0, L, t)
        da = -A[L]
    else:
        L = cstart[j - 1]
        dv = _vel(V, A, T0, j, t) - _vel(V, A, T0, L, t)
        da = A[j] - A[L]
    x = s[j] * dv
    y = s[j] * da
    if y < 0.0:
        return t + max(x, 0.0) / (-y)
    if y == 0.0 and x <= 0.0:
        return t
    return np.inf


@njit(cache=True, inline="always")
def _refresh(a0, b0, t, n, gz, cd, opt, st, heap):
    """New accelerations in ``[a0..b0]`` and new event times on its boundaries."""
    cend, cstart, V, A, T0, M, s, stack, ctr = st
    hkey, hid, hpos, hsize = heap
    a = a0
    while a <= b0:
        b = cend[a]
        A[a] = _accel(a, b, n, gz, cd, s, M, ctr)
        a = b + 1
    j = a0
    while True:
        if j == 0:
            active = opt[O_ROUGH_A] == 1 and ctr[C_STUCK_A] == 0
        elif j == n:
            active = opt[O_ROUGH_B] == 1 and ctr[C_STUCK_B] == 0
        else:
            active = True
        te = _event_time(j, t, n, V, A, T0, s, cstart) if active else np.inf
        if te < np.inf:
            heap_set(hkey, hid, hpos, hsize, j, te)
        else:
            heap_remove(hkey, hid, hpos, hsize, j)
        if j > b0:
            break
        j = cend[j] + 1


@njit(cache=True)
def _plate_forces(n, m, gz, cd, cs, s, M, cend, cstart, ctr):
    """Forces ``q_0`` and ``q_N`` at the plate interfaces (holds where stuck)."""
    a = 0
    b = cend[0]
    base, slope = _force_line(a, b, n, m, gz, cd, cs, s, M, ctr)
    q0 = base
    L = cstart[n - 1]
    base, slope = _force_line(L, n - 1, n, m, gz, cd, cs, s, M, ctr)
    qn = base + slope * M[L]
    return q0, qn


@njit(cache=True)
def _record(k, t, n, m, gz, cd, cs, opt, st, vel_out, force_out, counts, extw):
    """Observables of the current state at output index ``k`` (time ``t``)."""
    cend, cstart, V, A, T0, M, s, stack, ctr = st
    rough_a = opt[O_ROUGH_A] == 1
    rough_b = opt[O_ROUGH_B] == 1
    n_clusters = 0
    n_plugs = 0
    max_w = 0
    n_ext = 0
    sum_ext = 0
    left = 0.0 if rough_a else np.nan
    a = 0
    vc = _vel(V, A, T0, 0, t)
    while True:
        b = cend[a]
        if b + 1 < n:
            vn = _vel(V, A, T0, b + 1, t)
        else:
            vn = 0.0 if rough_b else np.nan
        width = b - a + 1
        n_clusters += 1
        if width >= 2:
            n_plugs += 1
            max_w = max(max_w, width)
            has_l = not np.isnan(left)
            has_r = not np.isnan(vn)
            if has_l or has_r:
                is_max = (not has_l or vc > left) and (not has_r or vc > vn)
                is_min = (not has_l or vc < left) and (not has_r or vc < vn)
                if is_max or is_min:
                    n_ext += 1
                    sum_ext += width
        if opt[O_VEL] == 1:
            for i in range(a, b + 1):
                vel_out[k, i] = vc
        if opt[O_FORCES] == 1:
            base, slope = _force_line(a, b, n, m, gz, cd, cs, s, M, ctr)
            mk = 0.0
            for i in range(a, b + 2):
                if i > a:
                    mk += m[i - 1]
                force_out[k, i] = base + slope * mk
        if b + 1 >= n:
            break
        left = vc
        vc = vn
        a = b + 1
    counts[k, 0] = n_clusters
    counts[k, 1] = n_plugs
    counts[k, 2] = max_w
    counts[k, 3] = n_ext
    extw[k] = sum_ext / n_ext if n_ext > 0 else np.nan


@njit(cache=True)
def _diagnose(t, member, n, m, gz, cd, cs, opt, st, diag):
    """Momentum, external force and worst static ratio after an event time."""
    cend, cstart, V, A, T0, M, s, stack, ctr = st
    dg_t, dg_v, dg_m = diag
    i = ctr[C_DIAGN]
    dg_t = grow(dg_t, i)
    dg_m = grow(dg_m, i)
    if i >= dg_v.shape[0]:
        new = np.empty((max(16, 2 * dg_v.shape[0]), 3))
        new[: dg_v.shape[0]] = dg_v
        dg_v = new
    momentum = 0.0
    worst = 0.0
    total_mass = 0.0
    a = 0
    while a < n:
        b = cend[a]
        momentum += M[a] * _vel(V, A, T0, a, t)
        total_mass += M[a]
        _, _, _, w = _check_cluster(a, b, n, m, gz, cd, cs, s, M, ctr, True, RULE_RATIO)
        worst = max(worst, w)
        a = b + 1
    q0, qn = _plate_forces(n, m, gz, cd, cs, s, M, cend, cstart, ctr)
    dg_t[i] = t
    dg_v[i, 0] = momentum
    dg_v[i, 1] = total_mass * gz + qn - q0
    dg_v[i, 2] = worst
    dg_m[i] = member
    ctr[C_DIAGN] = i + 1
    return dg_t, dg_v, dg_m


@njit(cache=True)
def _init(v0, member, m, gz, cd, cs, opt, st, heap, logs):
    cend, cstart, V, A, T0, M, s, stack, ctr = st
    hkey, hid, hpos, hsize = heap
    n = m.shape[0]
    for c in range(N_CTR):
        if c != C_LOGN and c != C_DIAGN:
            ctr[c] = 0
    hsize[0] = 0
    hpos[:] = -1
    cend[:] = -1
    cstart[:] = -1
    i = 0
    while i < n:
        j = i
        msum = m[i]
        while j + 1 < n and v0[j + 1] == v0[i]:
            j += 1
            msum += m[j]
        cend[i] = j
        cstart[j] = i
        V[i] = v0[i]
        T0[i] = 0.0
        M[i] = msum
        ctr[C_CLUSTERS] += 1
        if j > i:
            ctr[C_PLUGS] += 1
        if j + 1 < n:
            s[j + 1] = 1 if v0[j + 1] > v0[j] else -1
        i = j + 1
    s[0] = 1
    s[n] = 1
    if opt[O_ROUGH_A] == 1:
        if v0[0] == 0.0:
            ctr[C_STUCK_A] = 1
        else:
            s[0] = 1 if v0[0] > 0.0 else -1
    if opt[O_ROUGH_B] == 1:
        if v0[n - 1] == 0.0:
            ctr[C_STUCK_B] = 1
        else:
            s[n] = 1 if v0[n - 1] < 0.0 else -1
    a = 0
    while a < n:
        b = cend[a]
        logs = _consolidate(a, -1, 0.0, member, m, gz, cd, cs, opt, st, logs)
        a = b + 1
    _refresh(0, n - 1, 0.0, n, gz, cd, opt, st, heap)
    return logs


@njit(cache=True)
def _process(j, t, member, m, gz, cd, cs, opt, st, heap, logs):
    """Resolve the meeting at boundary interface ``j`` at time ``t``."""
    cend, cstart, V, A, T0, M, s, stack, ctr = st
    hkey, hid, hpos, hsize = heap
    n = m.shape[0]
    heap_remove(hkey, hid, hpos, hsize, j)
    if j == 0 or j == n:
        a = 0 if j == 0 else cstart[n - 1]
        b = cend[a]
        V[a] = 0.0
        T0[a] = t
        flag = C_STUCK_A if j == 0 else C_STUCK_B
        ctr[flag] = 1
        logs = _consolidate(a, j, t, member, m, gz, cd, cs, opt, st, logs)
        if ctr[flag] == 1:
            logs = _log(logs[0], logs[1], logs[2], logs[3], ctr, opt, t, STICK, j, member)
        _refresh(a, b, t, n, gz, cd, opt, st, heap)
        return logs
    L = cstart[j - 1]
    bR = cend[j]
    vl = _vel(V, A, T0, L, t)
    vr = _vel(V, A, T0, j, t)
    sa, sb = _stuck(L, bR, n, ctr)
    mc = M[L] + M[j]
    V[L] = 0.0 if (sa or sb) else (M[L] * vl + M[j] * vr) / mc
    T0[L] = t
    M[L] = mc
    ctr[C_CLUSTERS] -= 1
    ctr[C_PLUGS] += 1 - (j - L >= 2) - (bR - j + 1 >= 2)
    cend[L] = bR
    cstart[bR] = L
    cend[j] = -1
    cstart[j - 1] = -1
    logs = _consolidate(L, j, t, member, m, gz, cd, cs, opt, st, logs)
    if cend[j] == -1:
        logs = _log(logs[0], logs[1], logs[2], logs[3], ctr, opt, t, MERGE, j, member)
    _refresh(L, bR, t, n, gz, cd, opt, st, heap)
    return logs


@njit(cache=True)
def advance(k_stop, t_out, t_end, member, m, gz, cd, cs, opt, st, heap, logs, diag,
            fst, vel_out, force_out, counts, extw):
    """Run events until output index ``k_stop`` has been recorded.

    ``fst[0]`` holds the convergence time (NaN until the stack is one cluster).
    Returns the (possibly reallocated) event log and diagnostics arrays.
    """
    cend, cstart, V, A, T0, M, s, stack, ctr = st
    hkey, hid, hpos, hsize = heap
    n = m.shape[0]
    max_events = opt[O_MAX_EVENTS]
    while True:
        tnext = hkey[0] if hsize[0] > 0 else np.inf
        while ctr[C_KOUT] < k_stop and t_out[ctr[C_KOUT]] < tnext:
            _record(ctr[C_KOUT], t_out[ctr[C_KOUT]], n, m, gz, cd, cs, opt, st,
                    vel_out, force_out, counts, extw)
            ctr[C_KOUT] += 1
        if ctr[C_KOUT] >= k_stop or tnext > t_end:
            return logs, diag
        if ctr[C_EVENTS] >= max_events:
            ctr[C_STATUS] = STATUS_MAX_EVENTS
            return logs, diag
        j = hid[0]
        logs = _process(j, tnext, member, m, gz, cd, cs, opt, st, heap, logs)
        if ctr[C_CLUSTERS] == 1 and np.isnan(fst[0]):
            fst[0] = tnext
        if opt[O_DIAG] == 1 and (hsize[0] == 0 or hkey[0] > tnext):
            diag = _diagnose(tnext, member, n, m, gz, cd, cs, opt, st, diag)


@njit(cache=True)
def start(v0, member, m, gz, cd, cs, opt, st, heap, logs, diag, fst):
    """Initial clusters and their consistent forces at ``t = 0``."""
    logs = _init(v0, member, m, gz, cd, cs, opt, st, heap, logs)
    fst[0] = 0.0 if st[8][C_CLUSTERS] == 1 else np.nan
    if opt[O_DIAG] == 1:
        diag = _diagnose(0.0, member, m.shape[0], m, gz, cd, cs, opt, st, diag)
    return logs, diag


@njit(cache=True)
def run_batch(v0, first, m, gz, cd, cs, opt, t_out, t_end, st, heap, logs, diag,
              vel_out, force_out, counts, extw, scalars, status):
    """All members of ``v0`` (members x N), one after the other, to ``t_end``.

    Row ``i`` is logged as member ``first + i``.

    ``scalars[i]`` receives (convergence_time, event_count, ambiguous_onsets);
    ``status[i]`` the member's status code.
    """
    ctr = st[8]
    fst = np.empty(1)
    k_all = t_out.shape[0]
    for i in range(v0.shape[0]):
        logs, diag = start(v0[i], first + i, m, gz, cd, cs, opt, st, heap, logs, diag, fst)
        logs, diag = advance(k_all, t_out, t_end, first + i, m, gz, cd, cs, opt, st, heap, logs, diag,
                             fst, vel_out[i], force_out[i], counts[i], extw[i])
        scalars[i, 0] = fst[0]
        scalars[i, 1] = ctr[C_EVENTS]
        scalars[i, 2] = ctr[C_AMBIG]
        status[i] = ctr[C_STATUS]
    return logs, diag
