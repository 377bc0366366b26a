"""Friction that follows the packing, in the time-stepping solver (``docs/model.md``,
"Friction that follows the packing").

A step of size ``h`` is solved with the coefficients of its start: every coefficient
of a frictional interface raised by ``K (phi_j - phi_eq)``, ``phi_eq`` at the inertial
number of the interface's last slip (mu(I); ``phi_c`` with constant friction). Then
each interface that slipped advances ``phi_j`` along the step's strain ``|slip_j| h / d``
by the exact solution at a constant ``phi_eq``, ``phi_eq / (1 - (1 - phi_eq / phi_j)
exp(-K phi_eq strain))``, ``phi_eq`` at the step's slip (:func:`follow`, which also sets
the next step's coefficients: the I of a step's end is the next one's start). With the
velocities of the implicit step this is first order in ``h``, as the step is; at a
constant slip rate (and with constant friction at any rate) it is exact along the
strain, since the solution over two strains is the solution over their sum. An
interface that did not slip keeps its ``phi`` bit for bit, and one at ``phi_j = phi_eq``
stays there.

``pack = (on, pa, coef, ai, cd0, cs0, c20, vp, ups)``: per interface whether it has friction
(1/0) and ``P area`` (the pressure times the area, which turns a coefficient into a
capacity; 0 where there is no friction), ``coef = (K, phi_c, a, d)``, per interface
``a / isc`` (mu(I): phi_eq = phi_c - (a / isc) |slip|, ``isc`` the slip at I = 1;
empty with constant friction) and the capacities without packing (``mu_d P area``,
``mu_s P area``, ``mu_2 P area``; the last empty for constant friction), and work
arrays of N + 2 and N + 1.
"""

import numpy as np

from ...jit import jit, jit_inline


@jit_inline
def _decay(x):
    """``exp(-x)`` for ``0 <= x < 1e-3`` by its series to x^4: the error, below x^5 / 120
    < 1e-17, is under the rounding of 1 (a step's ``x``, its strain times ``K phi_eq``,
    is mostly far below 1e-3; :func:`_redo` takes the others). Scalars only: it is
    inlined into the loop of :func:`follow`."""
    return 1.0 - x * (1.0 - 0.5 * x * (1.0 - x / 3.0 * (1.0 - 0.25 * x)))


@jit_inline
def _phi_eq(s, aj, phi_c, rated):
    """phi_eq at slip ``s``: ``phi_c - a I`` with ``aj = a / isc_j`` (mu(I), ``rated``),
    else ``phi_c``. Scalars only, as :func:`_decay`."""
    return phi_c - aj * abs(s) if rated else phi_c


@jit_inline
def _relaxed(p, eq, e):
    """phi after a strain whose decay factor is ``e``: ``phi_eq phi / (phi - (phi -
    phi_eq) e)``, the module docstring's solution with one division. Scalars only."""
    return eq * p / (p - (p - eq) * e)


@jit
def _redo(vp, pack, phi, caps, law):
    """The interfaces of a step whose strain :func:`_decay`'s series does not cover:
    ``phi`` by the exponential, and their capacities after it (``vp``: the padded
    velocities of :func:`follow`; ``law = (K, phi_c, h / d)``: the slip and ``x`` are
    computed as :func:`follow` computes them, so that the two agree on which interfaces
    are left here)."""
    on, pa, _, ai, cd0, cs0, c20, _, _ = pack
    cd, cs, c2 = caps
    k, phi_c, strain = law
    rated = ai.shape[0] > 0
    for j in range(on.shape[0]):
        s = vp[j + 1] - vp[j]
        eq = _phi_eq(s, ai[j] if rated else 0.0, phi_c, rated)
        x = k * eq * (abs(s) * strain)
        if on[j] == 0 or x < 1e-3 or phi[j] == eq:
            continue
        p = _relaxed(phi[j], eq, np.exp(-x))
        phi[j] = p
        up = k * (p - eq) * pa[j]
        cd[j] = cd0[j] + up
        cs[j] = cs0[j] + up
        if c2.shape[0] > 0:
            c2[j] = c20[j] + up


@jit
def follow(v, h, pack, phi, cd, cs, c2):
    """After a step of size ``h`` that ended at velocities ``v`` (``h = 0``: the start of a
    member): advance ``phi`` at every interface with friction that slipped in the step,
    and set the capacities of the next step, every coefficient raised by ``K (phi -
    phi_eq) P area`` with phi_eq at the slip of ``v``. Returns -1, or the first interface
    where a coefficient would be negative or phi_eq would not be positive (the run cannot
    go on).

    The loop reads the slips from the velocities padded with the plates' zeros, has no
    branch on the data (selects only) and calls no function with array arguments, so
    that it is vectorised; interfaces whose strain :func:`_decay`'s series does not
    cover are left to :func:`_redo`."""
    on, pa, coef, ai, cd0, cs0, c20, vp, ups = pack
    k, phi_c, strain = coef[0], coef[1], h / coef[3]
    rated, rate = ai.shape[0] > 0, c2.shape[0] > 0
    n = v.shape[0]
    vp[0] = 0.0
    vp[n + 1] = 0.0
    for i in range(n):
        vp[i + 1] = v[i]
    redo = 0
    bad = 0
    for j in range(n + 1):
        s = vp[j + 1] - vp[j]
        eq = _phi_eq(s, ai[j] if rated else 0.0, phi_c, rated)
        p = phi[j]
        x = k * eq * (abs(s) * strain)
        moved = (on[j] != 0) & (x > 0.0) & (p != eq)
        fresh = _relaxed(p, eq, _decay(x))
        p = fresh if moved & (x < 1e-3) else p
        phi[j] = p
        up = k * (p - eq) * pa[j]  # pa is 0 where there is no friction
        cd[j] = cd0[j] + up
        cs[j] = cs0[j] + up
        ups[j] = up  # (a store to c2 here, under a condition, stops the vectorising)
        redo += moved & (x >= 1e-3)
        bad += (on[j] != 0) & ((cd[j] < 0.0) | (eq <= 0.0))
    if rate:
        for j in range(n + 1):
            c2[j] = c20[j] + ups[j]
    if redo:
        _redo(vp, pack, phi, (cd, cs, c2), (k, phi_c, strain))
    if not bad:  # (an alarm raised before _redo may be false: checked again below)
        return -1
    for j in range(n + 1):  # which one (a run that stops: no need to be quick)
        eq = _phi_eq(vp[j + 1] - vp[j], ai[j] if rated else 0.0, phi_c, rated)
        if on[j] != 0 and (cd[j] < 0.0 or not eq > 0.0):
            return j
    return -1
