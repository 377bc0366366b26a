"""Batch driver of the exact solver: event loop, observables, diagnostics (numba).

:func:`run_batch` runs members one after the other. The event log and the
diagnostics go to fixed-capacity buffers; when one could overflow, the kernel
returns with ``ctr[C_RESULT]`` set to ``NEED_LOG`` or ``NEED_DIAG`` and the
caller grows the buffer and calls again; likewise ``PAUSE`` when the call's
event budget ``ctr[C_BUDGET]`` is spent, so the caller can show progress. The
state is all in arrays, so the run resumes exactly where it stopped. Nothing in
the kernel allocates.
"""

import numpy as np
from numba.cpython.unsafe.numbers import trailing_zeros

from ...observables import AREA_SHARE, EXT_WIDTH, add_cluster, put_counts, section_share
from ._forces import RULE_RATIO, check_cluster, force_line
from ._kernel import (O_DIAG, O_EVENTS, O_FORCES, O_MAX_EVENTS, O_PIPE, O_ROUGH_A, O_ROUGH_B,
                      O_VEL, init_state, process, vel)
from ._heap import front, heap_min, heap_min_call, key_bits
from ._layout import (C_AMBIG, C_BUDGET, C_CLUSTERS, C_DIAGN, C_EVENTS, C_HKIND, C_KOUT,
                      C_LOGN, C_PHASE, C_PLUGMAP, C_REC, C_RESULT, C_ROW, C_STATUS, C_TEV, F_A,
                      F_HKEY, F_M, F_T0, F_V, I_CEND, I_CSTART, I_S)
from ...jit import jit, jit_inline, prefetch, unmanaged
from ..base import STATUS_OK

DONE, NEED_LOG, NEED_DIAG, PAUSE = 0, 1, 2, 3
STATUS_MAX_EVENTS = 1  # a member's status beside base.STATUS_OK
#: columns of the per-member scalars the kernel writes
SCALAR_CONVERGENCE, SCALAR_EVENTS, SCALAR_AMBIGUOUS, N_SCALARS = 0, 1, 2, 3


@jit
def record(r, k, t, opt, F, I, ctr, vel_out, counts, floats):
    """Observables of row ``r`` at output index ``k`` (time ``t``); forces are
    :func:`record_forces`' (called apart: a call to it in here, even one never made,
    makes every record slower).

    Every observable but the cluster count is a plug's, so the plugs are visited
    through the bitmap kept at events (``C_PLUGMAP``), left to right, and the
    clusters are not walked: a record costs N/64 words and a few loads per plug.

    Each plug's share of the section is computed (:func:`dvf.observables.section_share`,
    two divisions), not read from an array of N + 1."""
    n = F.shape[1] - 1
    rough_a = opt[O_ROUGH_A] == 1
    rough_b = opt[O_ROUGH_B] == 1
    pipe = opt[O_PIPE] == 1
    n_plugs = 0
    max_w = 0
    n_ext = 0
    sum_ext = 0
    max_share = 0.0
    for w in range(n // 64 + 1):
        word = ctr[C_PLUGMAP + w]
        while word != 0:
            a = (w << 6) + trailing_zeros(word)
            word &= word - 1
            b = I[I_CEND, a]
            if a > 0:
                has_l = True
                left = vel(F, I[I_CSTART, a - 1], t)
            else:
                has_l = rough_a
                left = 0.0
            if b + 1 < n:
                has_r = True
                right = vel(F, b + 1, t)
            else:
                has_r = rough_b
                right = 0.0
            share = section_share(a, b, n, pipe)
            n_plugs, max_w, n_ext, sum_ext, max_share = add_cluster(
                b - a + 1, share, vel(F, a, t), has_l, left, has_r, right,
                n_plugs, max_w, n_ext, sum_ext, max_share)
    floats[r, k, EXT_WIDTH] = put_counts(counts[r], k, ctr[C_CLUSTERS], n_plugs, max_w, n_ext,
                                       sum_ext)
    floats[r, k, AREA_SHARE] = max_share
    if opt[O_VEL] == 1:
        record_velocity(r, k, t, F, I, ctr, vel_out)


@jit
def record_velocity(r, k, t, F, I, ctr, vel_out):
    """The velocities of row ``r`` at output index ``k`` (time ``t``).

    One pass over the layers computes ``V + A (t - T0)`` from every column of ``F``,
    branch-free, so the compiler vectorizes it; it is right at cluster starts and
    garbage elsewhere. Then each plug's span (from the bitmap) is filled with its
    start's velocity. Single layers, most clusters early in a run, cost no
    per-cluster work."""
    n = F.shape[1] - 1
    out = vel_out[r, k]
    v = F[F_V]
    acc = F[F_A]
    t0 = F[F_T0]
    for i in range(n):
        out[i] = v[i] + acc[i] * (t - t0[i])
    for w in range(n // 64 + 1):
        word = ctr[C_PLUGMAP + w]
        while word != 0:
            a = (w << 6) + trailing_zeros(word)
            word &= word - 1
            vc = out[a]
            for i in range(a + 1, I[I_CEND, a] + 1):
                out[i] = vc


@jit
def record_forces(r, k, model, F, I, ctr, force_out):
    """Interface forces of row ``r`` at output index ``k``, cluster by cluster."""
    m, gz, cd, cs = model
    n = m.shape[0]
    a = 0
    while a < n:
        b = I[I_CEND, a]
        base, slope = force_line(np.int64(a), np.int64(b), n, model, F, I, ctr)
        mk = 0.0
        for i in range(a, b + 2):
            if i > a:
                mk += m[i - 1]
            force_out[r, k, i] = base + slope * mk
        a = b + 1


@jit
def diagnose(t, model, F, I, ctr, dg, dg_m):
    """Momentum, external force and worst static ratio of the state at time ``t``.

    The external force is ``sum f + q_N - q_0`` (body forces and the two plate
    interfaces), so between event times momentum changes by exactly its
    integral; the worst ratio ``|q|/(mu_s P)`` is over every interface inside a
    cluster and every plate interface holding a cluster.
    """
    m, gz, cd, cs = model
    n = m.shape[0]
    i = ctr[C_DIAGN]
    momentum = 0.0
    worst = 0.0
    total_mass = 0.0
    a = 0
    while a < n:
        b = I[I_CEND, a]
        momentum += F[F_M, a] * vel(F, a, t)
        total_mass += F[F_M, a]
        _, _, _, w = check_cluster(np.int64(a), np.int64(b), n, model, F, I, ctr, np.bool_(True),
                                   np.int64(RULE_RATIO))
        worst = max(worst, w)
        a = b + 1
    q0, _ = force_line(np.int64(0), np.int64(I[I_CEND, 0]), n, model, F, I, ctr)
    L = I[I_CSTART, n - 1]
    base, slope = force_line(np.int64(L), np.int64(n - 1), n, model, F, I, ctr)
    qn = base + slope * F[F_M, L]
    dg[i, 0] = t
    dg[i, 1] = momentum
    dg[i, 2] = total_mass * gz + qn - q0
    dg[i, 3] = worst
    dg_m[i] = ctr[C_ROW]
    ctr[C_DIAGN] = i + 1


@jit_inline
def _prefetch_motion(F, a):
    """Ask for what gives the velocity of the cluster starting at ``a``: its ``V``, ``A``
    and ``T0`` (a line of each row)."""
    prefetch(F, F_V, a)
    prefetch(F, F_A, a)
    prefetch(F, F_T0, a)


@jit_inline
def _prefetch_first(j, F, I):
    """Ask for the lines an event at interface ``j`` (> 0) reads first: those it finds
    from ``j`` alone."""
    prefetch(I, I_CSTART, j - 1)
    prefetch(I, I_CEND, j)
    prefetch(F, F_HKEY, j)
    _prefetch_motion(F, j)
    prefetch(F, F_M, j)


@jit_inline
def prefetch_ahead(n, F, I, ctr):
    """Ask for the lines of the events after the next one, from the block queue's front.

    A merge at ``j`` reads three stages of lines, each found from the one before: those
    at ``j``; then at the two clusters' starts ``L = CSTART[j-1]`` and ends, and at the
    right neighbour ``CEND[j] + 1``; then the left neighbour's state at
    ``CSTART[L-1]``. At 10^6 layers each stage is a cache miss. So before each event the
    first stage of the event three ahead is asked for, the second of the one two ahead
    (its first stage has arrived by then), and the third of the one after the next:
    the misses of three events overlap, where one event's waited on each other. Only a
    hint: stale entries (the events before change the clusters) cost a wasted load."""
    j = front(ctr, 3)
    if j > 0:
        _prefetch_first(j, F, I)
    j = front(ctr, 2)
    if j > 0:
        a = I[I_CSTART, j - 1]
        if a >= 0:
            _prefetch_motion(F, a)
            prefetch(F, F_M, a)
            prefetch(F, F_HKEY, a)
            prefetch(I, I_S, a)
            prefetch(I, I_CEND, a)
            if a > 0:
                prefetch(I, I_CSTART, a - 1)
        if j < n:
            b = I[I_CEND, j]
            if b >= 0:
                prefetch(I, I_CSTART, b)
                prefetch(I, I_S, b + 1)
                prefetch(F, F_HKEY, b + 1)
                if b + 1 < n:
                    _prefetch_motion(F, b + 1)
    j = front(ctr, 1)
    if j > 0:
        a = I[I_CSTART, j - 1]
        if a > 0:
            a = I[I_CSTART, a - 1]
            if a >= 0:
                _prefetch_motion(F, a)


@jit
def advance(r, model, run, state, bufs, out):
    """Run row ``r``'s events until every output time is recorded or ``t_end`` passes.

    Arguments as :func:`run_batch`'s. Returns False if it stopped early for a buffer
    (``ctr[C_RESULT]``).
    """
    # views without reference counting, made here so the compiler sees their
    # NULL owners and drops the counting from the inlined per-event code
    m, gz, cd, cs = model
    m, cd, cs = unmanaged(m), unmanaged(cd), unmanaged(cs)
    opt, t_out, t_end = run
    opt, t_out = unmanaged(opt), unmanaged(t_out)
    F, I, ctr = state
    F, I, ctr = unmanaged(F), unmanaged(I), unmanaged(ctr)
    log_t, log_i, dg, dg_m = bufs
    log_t, log_i, dg, dg_m = unmanaged(log_t), unmanaged(log_i), unmanaged(dg), unmanaged(dg_m)
    vel_out, force_out, counts, floats, scalars, _ = out
    vel_out, force_out, counts = unmanaged(vel_out), unmanaged(force_out), unmanaged(counts)
    floats, scalars = unmanaged(floats), unmanaged(scalars)
    model = (m, gz, cd, cs)
    n = m.shape[0]
    nt = t_out.shape[0]
    log = (log_t, log_i)
    # joins at one instant (<= N + 1), the onset rule's (<= N + 1), rejoins and what
    # giving way again logs (<= 2N)
    log_room = 4 * n + 8
    while True:
        tnext, jnext = heap_min(F, I, ctr)
        if ctr[C_HKIND] == 1:
            prefetch_ahead(n, F, I, ctr)
        elif jnext > 0:
            _prefetch_first(jnext, F, I)
        while ctr[C_KOUT] < nt and t_out[ctr[C_KOUT]] < tnext:
            k = ctr[C_KOUT]
            if (k > 0 and ctr[C_EVENTS] == ctr[C_REC]
                    and key_bits(t_out[k - 1]) > ctr[C_TEV]):
                # no event since the last output, which came after the last event: the
                # clusters, and the order of each one's velocity against its neighbours'
                # (which changes only where two meet, an event, or where two that were
                # equal at an event part), are as they were, and so is every observable
                for c in range(counts.shape[2]):  # loops: a slice copy compiles numba's
                    counts[r, k, c] = counts[r, k - 1, c]  # shape-error machinery (4 s)
                for c in range(floats.shape[2]):
                    floats[r, k, c] = floats[r, k - 1, c]
                if opt[O_VEL] == 1:
                    record_velocity(r, k, t_out[k], F, I, ctr, vel_out)
            else:
                record(r, k, t_out[k], opt, F, I, ctr, vel_out, counts, floats)
            ctr[C_REC] = ctr[C_EVENTS]
            if opt[O_FORCES] == 1:
                record_forces(r, ctr[C_KOUT], model, F, I, ctr, force_out)
            ctr[C_KOUT] += 1
        if ctr[C_KOUT] >= nt or tnext > t_end:
            return True
        if ctr[C_EVENTS] >= opt[O_MAX_EVENTS]:
            ctr[C_STATUS] = STATUS_MAX_EVENTS
            return True
        if opt[O_EVENTS] == 1 and ctr[C_LOGN] + log_room > log_t.shape[0]:
            ctr[C_RESULT] = NEED_LOG
            return False
        if opt[O_DIAG] == 1 and ctr[C_DIAGN] + 1 > dg.shape[0]:
            ctr[C_RESULT] = NEED_DIAG
            return False
        if ctr[C_BUDGET] <= 0:
            ctr[C_RESULT] = PAUSE
            return False
        ctr[C_BUDGET] -= 1
        process(jnext, tnext, model, opt, F, I, ctr, log)
        ctr[C_TEV] = key_bits(tnext)
        if ctr[C_CLUSTERS] == 1 and np.isnan(scalars[r, SCALAR_CONVERGENCE]):
            scalars[r, SCALAR_CONVERGENCE] = tnext
        if opt[O_DIAG] == 1 and heap_min_call(F, I, ctr)[0] > tnext:
            diagnose(tnext, model, F, I, ctr, dg, dg_m)


@jit
def run_batch(v0, model, run, state, bufs, out):
    """Rows of ``v0`` (members x N), one after the other; row ``r`` is member ``r``.

    ``model = (m, gz, cd, cs)``: layer masses, body force per unit mass, ``mu_d P`` and
    ``mu_s P`` per interface (each an array of one where uniform, read with
    :func:`._forces.cap`); ``run = (opt, t_out, t_end)``: the integer options
    (``O_*``), the output times and the end time; ``state = (F, I, ctr)`` (see
    :mod:`._layout`); ``bufs = (log_t, log_i, dg, dg_m)``: the event log and the
    diagnostics; ``out = (vel_out, force_out, counts, floats, scalars, status)``: the
    outputs, ``scalars[r]`` receiving (convergence_time, event_count,
    ambiguous_onsets) and ``status[r]`` the member's status code.

    Resumable: progress is kept in ``ctr`` (``C_ROW``, ``C_PHASE``); set both
    to 0 for a new batch. Returns with ``ctr[C_RESULT]`` = ``DONE`` or a buffer request.
    """
    v0 = unmanaged(v0)
    m, gz, cd, cs = model
    m, cd, cs = unmanaged(m), unmanaged(cd), unmanaged(cs)
    opt = unmanaged(run[0])
    F, I, ctr = state
    F, I, ctr = unmanaged(F), unmanaged(I), unmanaged(ctr)
    log_t, log_i, dg, dg_m = bufs
    log_t, log_i, dg, dg_m = unmanaged(log_t), unmanaged(log_i), unmanaged(dg), unmanaged(dg_m)
    vel_out, force_out, counts, floats, scalars, status = out
    out = (unmanaged(vel_out), unmanaged(force_out), unmanaged(counts), unmanaged(floats),
           unmanaged(scalars), unmanaged(status))
    scalars, status = out[4], out[5]
    model = (m, gz, cd, cs)
    run = (opt, unmanaged(run[1]), run[2])
    state = (F, I, ctr)
    bufs = (log_t, log_i, dg, dg_m)
    n = m.shape[0]
    ctr[C_RESULT] = DONE
    while ctr[C_ROW] < v0.shape[0]:
        r = ctr[C_ROW]
        if ctr[C_PHASE] == 0:
            if opt[O_EVENTS] == 1 and ctr[C_LOGN] + 4 * n + 8 > log_t.shape[0]:
                ctr[C_RESULT] = NEED_LOG
                return
            if opt[O_DIAG] == 1 and ctr[C_DIAGN] + 1 > dg.shape[0]:
                ctr[C_RESULT] = NEED_DIAG
                return
            ctr[C_STATUS] = STATUS_OK
            ctr[C_KOUT] = 0
            ctr[C_TEV] = 0  # the set-up's splits and sticks happen at t = 0
            init_state(v0[r], model, opt, F, I, ctr, (log_t, log_i))
            scalars[r, SCALAR_CONVERGENCE] = 0.0 if ctr[C_CLUSTERS] == 1 else np.nan
            if opt[O_DIAG] == 1:
                diagnose(0.0, model, F, I, ctr, dg, dg_m)
            ctr[C_PHASE] = 1
        if not advance(r, model, run, state, bufs, out):
            return
        if opt[O_VEL] == 1:  # the output times not reached (past t_end): NaN
            vel_out = out[0]
            for k in range(ctr[C_KOUT], vel_out.shape[1]):
                vel_out[r, k, :] = np.nan
        scalars[r, SCALAR_EVENTS] = ctr[C_EVENTS]
        scalars[r, SCALAR_AMBIGUOUS] = ctr[C_AMBIG]
        status[r] = ctr[C_STATUS]
        ctr[C_PHASE] = 0
        ctr[C_ROW] = r + 1
