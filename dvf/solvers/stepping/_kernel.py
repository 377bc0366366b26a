"""Compiled core of the Moreau-Jean time-stepping solver (``docs/model.md``, numerical methods).

One implicit Euler step in velocities of size ``h`` is the weighted TV proximal
problem of :mod:`._tv` with ``y_i = v_i + h g cos(tilt)`` and edge weights
``h mu_s P`` at interfaces stuck at the last step (equal velocities; a rough
plate with the layer at rest) and ``h mu_d P`` at sliding ones, raised to ``h mu_s P``
where a sliding interface's slip reverses in the step (:func:`coulomb_step`). Steps are
at most ``dt`` long: each interval between output times is cut into equal
steps, so the last one lands exactly on the output time.
"""

import numpy as np

from ...observables import row_stats
from ...jit import jit, jit_inline
from ._mui import N_WORK
from ._packing import follow
from ._plugs import mui_collapsed, plug_work
from ._tv import tv_prox


@jit
def _record(v, rough_a, rough_b, cum, r, k, vel_out, keep_vel, counts, floats):
    if keep_vel:
        for i in range(v.shape[0]):
            vel_out[r, k, i] = v[i]
    # clusters are runs of exactly equal velocities: the prox copies them exactly
    row_stats(v, rough_a, rough_b, 0.0, cum, counts[r], k, floats[r])


@jit
def _one_cluster(v):
    for i in range(1, v.shape[0]):
        if v[i] != v[0]:
            return False
    return True


@jit_inline
def _slip(v, j):
    """The slip across interface ``j`` (0..N): the velocity on its B side minus the
    velocity on its A side, a plate counting as at rest."""
    n = v.shape[0]
    right = v[j] if j < n else 0.0
    left = v[j - 1] if j > 0 else 0.0
    return right - left


@jit_inline
def _reversed(before, after):
    """Whether a slip changed sign (bitwise, without branches: the signs of slips are as good
    as random, and a branch on them is mispredicted about every other interface)."""
    return ((before > 0.0) & (after < 0.0)) | ((before < 0.0) & (after > 0.0))


@jit
def _any_reversal(old, v, cs, cd, rough_a, rough_b):
    """Whether the slip of some interface with ``mu_s P > mu_d P`` changed sign from
    ``old`` to ``v`` (rough plates included)."""
    n = v.shape[0]
    found = False
    for j in range(1, n):
        found |= _reversed(old[j] - old[j - 1], v[j] - v[j - 1]) & (cs[j] > cd[j])
    found |= rough_a & (cs[0] > cd[0]) & _reversed(old[0], v[0])
    return found | (rough_b & (cs[n] > cd[n]) & _reversed(-old[n - 1], -v[n - 1]))


@jit
def _largest_inertial_number(v, c2, isc):
    """The largest ``I_j = |slip_j| / isc_j`` over the interfaces with friction (``c2 > 0``;
    ``isc``: the slip at ``I = 1``)."""
    top = 0.0
    for j in range(c2.shape[0]):
        if c2[j] > 0.0:
            top = max(top, abs(_slip(v, j)) / isc[j])
    return top


#: ``flag`` of :func:`coulomb_step`: an interface's weight as the last step set it, raised
#: to the static bound because its slip reversed, or lowered again because it reversed
#: even so (a crossing)
AS_SET, RAISED, CROSSED = 0, 1, 2


@jit
def coulomb_step(v, model, h, plates, work, tv):
    """One implicit Euler step of constant (Coulomb) friction, ``v`` updated in place.

    The step is the weighted TV prox of :mod:`._tv` with ``y_i = v_i + h g cos(tilt)`` and
    edge weights ``h mu_s P`` where the interface stuck at the last step, ``h mu_d P`` where
    it slid. A sliding interface whose slip changes sign in that solution met its
    neighbour during the step, and the meeting may need a force between ``mu_d P`` and
    ``mu_s P`` to stick, which the dynamic weight cannot give: its weight is raised to the
    static bound and the step solved again. Where the slip reverses even then, the two
    sides cross (more than ``mu_s P`` is needed) and the dynamic weight is restored. Each
    interface is raised at most once and restored at most once, so the rounds end; a
    step in which no slip reverses is solved once. ``model`` is :func:`run_member`'s;
    ``plates = (rough_a, rough_b, gap)``, ``gap`` whether any interface has ``mu_s P >
    mu_d P`` (where none has, no slip is checked); ``work = (y, old, lam, flag)``, arrays
    of N, N, N + 1 and N + 1; ``tv`` the prox's ``(x, a, b, tm, tp)``.
    """
    m, gz, cd, cs = model[0], model[1], model[2], model[3]
    rough_a, rough_b, gap = plates
    y, old, lam, flag = work
    x, a, b, tm, tp = tv
    n = v.shape[0]
    for i in range(n):
        old[i] = v[i]
        y[i] = v[i] + h * gz
    # weights: static where stuck at the last step, dynamic where sliding
    lam[0] = h * (cs[0] if (rough_a and v[0] == 0.0) else cd[0])
    lam[n] = h * (cs[n] if (rough_b and v[n - 1] == 0.0) else cd[n])
    for j in range(1, n):
        lam[j] = h * (cs[j] if v[j] == v[j - 1] else cd[j])
    if not rough_a:
        lam[0] = 0.0
    if not rough_b:
        lam[n] = 0.0
    tv_prox(y, m, lam, v, x, a, b, tm, tp)
    if not gap or not _any_reversal(old, v, cs, cd, rough_a, rough_b):
        return
    for j in range(n + 1):
        flag[j] = AS_SET
    while True:
        changed = False
        for j in range(n + 1):
            if not cs[j] > cd[j] or (j == 0 and not rough_a) or (j == n and not rough_b):
                continue  # no gap between the bounds, or a smooth plate
            before = _slip(old, j)
            if before == 0.0:
                continue  # stuck at the last step: already at its static bound
            if flag[j] == CROSSED or not _reversed(before, _slip(v, j)):
                continue
            if flag[j] == AS_SET:
                lam[j] = h * cs[j]
                flag[j] = RAISED
            else:
                lam[j] = h * cd[j]
                flag[j] = CROSSED
            changed = True
        if not changed:
            return
        tv_prox(y, m, lam, v, x, a, b, tm, tp)


#: per-member state between kernel calls: integers ``si`` and floats ``sf``
S_OUT, S_STEP, S_COUNT, S_STEPS, S_PHASE, S_STATUS, S_ITER, S_ITER_MAX, S_RETRY, S_BAD = \
    range(10)
#: three slots for :func:`._plugs.mui_collapsed`'s memory: the steps it still leaves
#: out, the breaks in a row, and the chains the last step was solved on
S_PLUGS = 10
N_SI = 13
#: ``si[S_STATUS]``: the member finished, ran out of steps, a mu(I) step did not solve,
#: or the packing took a coefficient below 0 (or phi_eq to 0) at interface ``si[S_BAD]``
OK, OUT_OF_STEPS, NOT_SOLVED, BAD_PACKING = 0, 1, 2, 3
F_NOW, F_START, F_SPAN, F_CONV, F_IMAX = 0, 1, 2, 3, 4
N_SF = 5
NEW_MEMBER, NEW_INTERVAL, STEPPING = 0, 1, 2


@jit
def n_work(n, rate):
    """Columns of the mu(I) step's work arrays (1 for constant friction)."""
    return n + 2 if rate else 1


@jit
def step_work(n, rate, si):
    """The work arrays of :func:`run_member` for ``n`` layers (``rate``: mu(I)), made once
    a solve and passed to every call, so that their pages are touched once a solve, not
    once a call. ``si`` is the solve's integer state, whose :data:`S_PLUGS` slots the
    chain of plugs keeps its memory in."""
    nw = n_work(n, rate)
    nr = n if rate else 0  # the chain of clusters of a mu(I) step (._plugs)
    return ((np.empty((N_WORK, nw)), np.empty((4, nw), np.int64)), np.empty(n),
            np.empty(n + 1), (np.empty(2 * n + 4), np.empty(2 * n + 4),
                              np.empty(2 * n + 4), np.empty(n), np.empty(n)),
            np.empty(0 if rate else n), np.empty(0 if rate else n + 1, np.int8),
            np.empty(n if rate else 0), np.empty(n + 1 if rate else 0),
            plug_work(nr, si[S_PLUGS:S_PLUGS + 3]))


@jit
def run_member(v0, model, run, out, state, budget, pack, scratch):
    """Step one member from ``v0`` through the output times, at most ``budget`` steps a call.

    ``model = (m, gz, cd, cs, c2, us, isc)``: layer masses, body force per unit mass,
    ``mu_d P`` and ``mu_s P`` per interface, and for rate-dependent friction ``mu_2 P``,
    the slip at ``I = i_0`` and the slip at ``I = 1`` per interface
    (:attr:`dvf.Scene.slip_scale`, :attr:`dvf.Scene.inertial_scale`; empty arrays for
    constant friction);
    ``run = (times, dt, max_steps, rough_a, rough_b, keep_vel, cum)`` (``cum``: the
    cross-section share of layers ``1..i``, :attr:`dvf.Scene.section_cumulative`);
    ``out = (vel_out, counts, floats, phi_out)``: this member's outputs, each with a
    leading axis of length 1 (``phi_out``: the packing per interface at each output time
    where it is kept, else of size 1); ``state = (v, sf, si, q, phi)``: its velocities,
    the counters above, the interface forces of the last mu(I) step and the packing,
    ``si[S_PHASE] = NEW_MEMBER`` to start; ``pack``: ``(phi_0, pack)`` with ``pack`` as
    :mod:`._packing` has it (``phi_0`` empty: no packing; then ``model``'s capacities are
    fixed, else they are this member's to change). Resumable:
    returns False when the budget is spent, True once every output time is recorded;
    then ``sf[F_CONV]`` is the convergence time (first step end with one cluster, 0 if
    the stack starts as one and the first step keeps it so; NaN if none), ``sf[F_IMAX]`` the largest inertial number at a step end (mu(I); 0
    otherwise), ``si[S_STEPS]`` the steps taken, ``si[S_ITER]`` and ``si[S_ITER_MAX]``
    the Newton iterations of the mu(I) steps in all and at most in one step (failed
    attempts included), ``si[S_RETRY]`` the mu(I) steps that needed a second start or
    substeps, and
    ``si[S_STATUS]`` :data:`OK`, :data:`OUT_OF_STEPS` or :data:`NOT_SOLVED`.
    """
    m, gz, cd, cs, c2, us, isc = model
    times, dt, max_steps, rough_a, rough_b, keep_vel, cum = run
    vel_out, counts, floats, phi_out = out
    v, sf, si, q, phi = state
    phi_0, law = pack
    packed = phi_0.shape[0] > 0
    rate = c2.shape[0] > 0
    (work, segs), y, lam, (x, a, b, tm, tp), old, flag, keep_v, keep_q, red = scratch
    n = v.shape[0]
    nt = times.shape[0]
    plates = (rough_a, rough_b, bool(np.any(cs > cd)))
    spent = np.zeros(3, np.int64)
    if si[S_PHASE] == NEW_MEMBER:
        for i in range(n):
            v[i] = v0[i]
        sf[F_NOW] = 0.0
        # one cluster at t = 0 counts as converged then only if the first step keeps it
        # one (a stack at rest on an incline breaks at once), as in the exact solver,
        # whose onset at t = 0 comes before its first check: -1 marks it pending
        sf[F_CONV] = -1.0 if _one_cluster(v) else np.nan
        sf[F_IMAX] = _largest_inertial_number(v, c2, isc) if rate else 0.0
        si[S_STEPS] = 0
        si[S_STATUS] = OK
        si[S_ITER] = 0
        si[S_ITER_MAX] = 0
        si[S_RETRY] = 0
        for j in range(q.shape[0]):
            q[j] = 0.0
        if packed:
            for j in range(phi_0.shape[0]):
                phi[j] = phi_0[j]
            si[S_BAD] = follow(v, 0.0, law, phi, cd, cs, c2)  # the first step's coefficients
            if si[S_BAD] >= 0:
                si[S_STATUS] = BAD_PACKING
                return True
        si[S_OUT] = 0
        si[S_PHASE] = NEW_INTERVAL
    while si[S_OUT] < nt:
        k = si[S_OUT]
        target = times[k]
        if si[S_PHASE] == NEW_INTERVAL:
            span = target - sf[F_NOW]
            # equal steps of at most dt that end exactly on the output time (no sliver
            # steps from accumulated rounding)
            si[S_COUNT] = int(np.ceil(span / dt * (1.0 - 1e-12))) if span > 0.0 else 0
            sf[F_START] = sf[F_NOW]
            sf[F_SPAN] = span
            si[S_STEP] = 0
            si[S_PHASE] = STEPPING
        span = sf[F_SPAN]
        count = si[S_COUNT]
        t_start = sf[F_START]
        while si[S_STEP] < count:
            if si[S_STEPS] >= max_steps:
                si[S_STATUS] = OUT_OF_STEPS
                break
            if budget <= 0:
                return False
            budget -= 1
            s = si[S_STEP]
            h = span / count
            t_new = target if s == count - 1 else t_start + (s + 1) * h
            if rate:
                solved = mui_collapsed(v, gz, (m, (cs, c2, us), h), (rough_a, rough_b), q, y,
                                       (work, segs), (lam, (x, a, b, tm, tp)),
                                       (keep_v, keep_q), spent, red)
                si[S_ITER] += spent[0]
                si[S_ITER_MAX] = max(si[S_ITER_MAX], spent[0])
                si[S_RETRY] += 1 if spent[1] > 0 else 0
                if not solved:
                    si[S_STATUS] = NOT_SOLVED
                    break
                sf[F_IMAX] = max(sf[F_IMAX], _largest_inertial_number(v, c2, isc))
            else:
                coulomb_step(v, model, h, plates, (y, old, lam, flag), (x, a, b, tm, tp))
            if packed:  # the packing the step sheared, and the next step's coefficients
                si[S_BAD] = follow(v, h, law, phi, cd, cs, c2)
                if si[S_BAD] >= 0:
                    si[S_STATUS] = BAD_PACKING
                    sf[F_NOW] = t_new
                    break
            sf[F_NOW] = t_new
            si[S_STEPS] += 1
            si[S_STEP] = s + 1
            if sf[F_CONV] < 0.0:
                sf[F_CONV] = 0.0 if _one_cluster(v) else np.nan
            elif np.isnan(sf[F_CONV]) and _one_cluster(v):
                sf[F_CONV] = t_new
        if si[S_STATUS] != OK:
            return True
        _record(v, rough_a, rough_b, cum, 0, k, vel_out, keep_vel, counts, floats)
        if packed and phi_out.shape[2] == phi.shape[0]:
            for j in range(phi.shape[0]):
                phi_out[0, k, j] = phi[j]
        si[S_OUT] = k + 1
        si[S_PHASE] = NEW_INTERVAL
    if sf[F_CONV] < 0.0:  # no step taken (every output at t = 0)
        sf[F_CONV] = 0.0
    return True
