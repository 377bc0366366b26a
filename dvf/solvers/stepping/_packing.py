"""Friction that follows the packing, in the time-stepping solver (``docs/model.md``,
"Friction that follows the packing").

A step of size ``h`` is solved with the coefficients of its start: every coefficient
of a frictional interface raised by ``K (phi_j - phi_eq)``, ``phi_eq`` at the inertial
number of the interface's last slip (mu(I); ``phi_c`` with constant friction). Then
each interface that slipped advances ``phi_j`` along the step's strain ``|slip_j| h / d``
by the exact solution at a constant ``phi_eq``, ``phi_eq / (1 - (1 - phi_eq / phi_j)
exp(-K phi_eq strain))``, ``phi_eq`` at the step's slip. With the velocities of the
implicit step this is first order in ``h``, as the step is; at a constant slip rate (and
with constant friction at any rate) it is exact along the strain. An interface that did
not slip keeps its ``phi`` bit for bit, and one at ``phi_j = phi_eq`` stays there.

``pack = (on, pa, coef, cd0, cs0, c20)``: per interface whether it has friction (1/0),
``P area`` (the pressure times the area, which turns a coefficient into a capacity),
``coef = (K, phi_c, a, d)`` and the capacities without packing (``mu_d P area``, ``mu_s
P area``, ``mu_2 P area``; the last empty for constant friction).
"""

import numpy as np

from ...jit import jit, jit_inline


@jit_inline
def _slip(v, j):
    n = v.shape[0]
    return (v[j] if j < n else 0.0) - (v[j - 1] if j > 0 else 0.0)


@jit_inline
def _phi_eq(slip, j, phi_c, a, isc):
    """phi_eq at the inertial number of ``slip`` (``isc``: the slip at I = 1; empty with
    constant friction, where phi_eq is phi_c)."""
    if isc.shape[0] == 0 or a == 0.0:
        return phi_c
    return phi_c - a * abs(slip) / isc[j]


@jit
def shift(v, pack, phi, cd, cs, c2, isc):
    """Set the capacities of the step that starts at velocities ``v``: ``cd``, ``cs`` (and
    ``c2``, mu(I)) raised by ``K (phi_j - phi_eq) P area`` where there is friction.
    Returns -1, or the first interface where a coefficient would be negative or phi_eq
    would not be positive (the run cannot go on)."""
    on, pa, coef, cd0, cs0, c20 = pack
    k, phi_c, a = coef[0], coef[1], coef[2]
    rate = c2.shape[0] > 0
    bad = -1
    for j in range(on.shape[0]):
        if on[j] == 0:
            continue
        eq = _phi_eq(_slip(v, j), j, phi_c, a, isc)
        up = k * (phi[j] - eq) * pa[j]
        cd[j] = cd0[j] + up
        cs[j] = cs0[j] + up
        if rate:
            c2[j] = c20[j] + up
        if bad < 0 and (cd[j] < 0.0 or not eq > 0.0):
            bad = j
    return bad


@jit
def dilate(v, h, pack, phi, isc):
    """Advance ``phi`` over a step of size ``h`` that ended at velocities ``v``, at every
    interface with friction that slipped in it."""
    on, coef = pack[0], pack[2]
    k, phi_c, a, width = coef[0], coef[1], coef[2], coef[3]
    for j in range(on.shape[0]):
        s = _slip(v, j)
        if on[j] == 0 or s == 0.0:
            continue
        eq = _phi_eq(s, j, phi_c, a, isc)
        x = k * eq * (abs(s) * h / width)
        if x > 0.0:
            phi[j] = eq / (1.0 - (1.0 - eq / phi[j]) * np.exp(-x))
