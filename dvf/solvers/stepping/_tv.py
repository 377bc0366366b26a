"""Exact weighted 1-D total-variation proximal step in O(N) (numba).

Solves ::

    min_v  sum_i m_i/2 (v_i - y_i)^2 + sum_{k=1}^{N-1} lam_k |v_k - v_{k-1}|
                                    + lam_0 |v_0| + lam_N |v_{N-1}|

(``lam_0`` / ``lam_N``: edges to a plate at rest; 0 for a smooth plate) by
Johnson's dynamic programming (N. A. Johnson, J. Comput. Graph. Stat. 22 (2013)
246), with per-node weights ``m`` and per-edge weights ``lam``. The forward pass
keeps the derivative of the message ``f_k'(b)``, an increasing piecewise-linear
function, as knots with increments of its coefficients; clipping it to
``[-lam_k, lam_k]`` pops knots from both ends and pushes two, so the whole pass
is O(N) whatever the data (no slow cases). A plate adds a jump of ``2 lam_0``
at 0 to the first derivative. The backward pass clips: ``v_k = clip(v_{k+1},
tm_k, tp_k)``, so layers in one plug come out exactly equal, and a layer held
by a plate exactly 0.
"""

import numpy as np

from ...jit import jit


@jit
def tv_prox(y, m, lam, out, x, a, b, tm, tp):
    """Write the minimiser into ``out`` (length N). ``lam`` has N + 1 entries (edges
    0..N as above). Work arrays: ``x``, ``a``, ``b`` of length 2N + 4, ``tm``, ``tp``
    of length N. Returns the number of knots visited (at most 4N + 2: each step
    pushes two knots and visits each only once before popping it, or one more
    time where it stops)."""
    n = y.shape[0]
    c = n + 1  # knots live in x[l..r]; each step moves l down and r up by at most one
    l = c
    r = c - 1  # empty
    # f_0'(b) = m_0 (b - y_0) + lam_0 sign(b): left coefficients, a jump knot at 0
    visits = 0
    la = m[0]
    lb = -m[0] * y[0] - lam[0]
    ra = m[0]
    rb = -m[0] * y[0] + lam[0]
    if lam[0] > 0.0:
        l = c
        r = c
        x[c] = 0.0
        a[c] = 0.0
        b[c] = 2.0 * lam[0]
    for k in range(n):
        lk = lam[k + 1]  # edge to the next node (the plate B edge for the last node)
        # tm: f_k'(tm) = -lk, scanning knots from the left
        ca = la
        cb = lb
        lo = l
        found = False
        tmk = 0.0
        while lo <= r:
            visits += 1
            if ca * x[lo] + cb >= -lk:
                tmk = (-lk - cb) / ca
                found = True
                break
            ca += a[lo]
            cb += b[lo]
            while lo + 1 <= r and x[lo + 1] == x[lo]:  # knots at one place act together
                lo += 1
                ca += a[lo]
                cb += b[lo]
            if ca * x[lo] + cb >= -lk:  # a jump across the level at this knot
                tmk = x[lo]
                found = True
                lo += 1
                break
            lo += 1
        if not found:
            tmk = (-lk - cb) / ca
        alo = ca
        blo = cb
        # tp: f_k'(tp) = +lk, scanning knots from the right
        ca = ra
        cb = rb
        hi = r
        found = False
        tpk = 0.0
        while hi >= lo:
            visits += 1
            if ca * x[hi] + cb <= lk:
                tpk = (lk - cb) / ca
                found = True
                break
            ca -= a[hi]
            cb -= b[hi]
            while hi - 1 >= lo and x[hi - 1] == x[hi]:
                hi -= 1
                ca -= a[hi]
                cb -= b[hi]
            if ca * x[hi] + cb <= lk:
                tpk = x[hi]
                found = True
                hi -= 1
                break
            hi -= 1
        if not found:
            tpk = (lk - cb) / ca
        ahi = ca
        bhi = cb
        if tpk < tmk:  # rounding: the two levels meet inside one segment
            tpk = tmk
        tm[k] = tmk
        tp[k] = tpk
        if k == n - 1:
            break
        # clipped message plus the next node's data term
        l = lo - 1
        x[l] = tmk
        a[l] = alo
        b[l] = blo + lk
        r = hi + 1
        x[r] = tpk
        a[r] = -ahi
        b[r] = lk - bhi
        mk = m[k + 1]
        la = mk
        lb = -mk * y[k + 1] - lk
        ra = mk
        rb = -mk * y[k + 1] + lk
    # the plate B node is at 0 (with lam_N = 0: no pull, the root of f_{N-1}')
    v = 0.0
    for k in range(n - 1, -1, -1):
        if v > tp[k]:
            v = tp[k]
        elif v < tm[k]:
            v = tm[k]
        out[k] = v
    return visits


def tv_work(n):
    """Work arrays for :func:`tv_prox` on ``n`` nodes."""
    return (np.empty(2 * n + 4), np.empty(2 * n + 4), np.empty(2 * n + 4), np.empty(n),
            np.empty(n))
