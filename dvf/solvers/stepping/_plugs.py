"""The mu(I) step with its plugs collapsed (``docs/solvers.md``, "mu(I) steps").

At the start of a step every cluster of layers with one velocity (a plug) moves
rigidly. If it stays rigid through the step, its inside asks nothing of the Newton
solve of :mod:`._mui`: the forces inside follow from its two boundary forces by the
momentum of each layer, ``q_(i+1) = q_i + m_i (v_i - y_i) / h``. So the step is first
solved on the chain of units, each plug one layer of the plug's mass, whose interfaces
are the plugs' boundaries. Then the velocities are spread over the layers and the
forces inside each plug rebuilt; where every rebuilt force is within its static bound
``mu_s P`` (and the interface has friction), each plug holds, the slip law holds at
every interface (no slip inside, solved at the boundaries), and the result is the
step's solution (the solve has one). Where some force inside a plug is beyond its
bound, that plug breaks in the step: it is opened into its layers (their forces inside
the last step's, its boundaries' the chain's) and the chain solved again, the plugs
that held still one unit each, until every unit left holds. A step where plugs holding
much of the stack break is solved whole.
"""

import numpy as np

from ...jit import jit
from ._mui import mui_advance

#: a step is collapsed when its clusters are at most this share of its layers (with
#: more, the chain of clusters is nearly the chain of layers, and the collapse is a
#: pass for nothing)
COLLAPSE_SHARE = 0.5
#: where plugs holding more than this share of the layers break in a step, the step is
#: solved whole and the collapse left out for 0, 1, 3, ... 63 steps as such steps follow
#: one another (a stack that starts to shear all through, where the attempt costs and
#: finds little)
BREAK_SHARE = 0.5
#: the chain is solved at most this many times a step (each time with the plugs that
#: broke opened) before the step is solved whole
ROUNDS = 4


@jit
def plug_work(n, memo):
    """The work arrays of :func:`mui_collapsed` for a stack of ``n`` layers (``n = 0``:
    a constant-friction run's, empty), with ``memo`` (3 integers) its memory between
    steps."""
    return (np.empty(n), np.empty(n), np.empty(n), np.empty(n + 1), np.empty(n + 1),
            np.empty(n + 1), np.empty(n + 1), np.empty(n + 1), np.empty(n + 1, np.int64),
            np.empty(n + 1, np.int64), np.zeros(3, np.int64), memo)


@jit
def mui_collapsed(v, gz, system, plates, q, y, scratch, prox, keep, spent, red):
    """One implicit mu(I) step in place, as :func:`._mui.mui_advance` (the same arguments,
    and ``red``: :func:`plug_work`'s arrays), solved first on the chain of plugs. Where
    some plugs break they are opened into their layers and the chain solved again (at
    most :data:`ROUNDS` times); where the plugs that break hold many layers
    (:data:`BREAK_SHARE`), or the chain does not solve, the step is solved whole, from
    the rebuilt forces of the plugs that held and the last step's forces elsewhere, and
    the collapse left out for a while after large breaks (``memo``: the steps still to
    leave out, the large breaks in a row, and the chains this step was solved on: 1 where
    the first held, up to :data:`ROUNDS` after plugs were opened, 0 where it was solved
    whole). Whether it solved."""
    m, law, h = system
    cs, c2, us = law
    rm, rv, rold, rcs, rc2, rus, rq, q0, start, after, rspent, memo = red
    n = v.shape[0]
    memo[2] = 0
    fresh = True
    for j in range(n + 1):
        if q[j] != 0.0:
            fresh = False
            break
    if fresh:  # a member's first step: the whole solve, from its own start
        memo[0] = 0
        memo[1] = 0
        return mui_advance(v, gz, system, plates, q, y, scratch, prox, keep, spent)
    if memo[0] > 0:  # plugs broke in the steps before: not yet
        memo[0] -= 1
        return mui_advance(v, gz, system, plates, q, y, scratch, prox, keep, spent)
    k = 1
    for i in range(1, n):  # the clusters, counted first (one compare a layer)
        k += v[i] != v[i - 1]
    if k > COLLAPSE_SHARE * n:
        return mui_advance(v, gz, system, plates, q, y, scratch, prox, keep, spent)
    k = 0
    i = 0
    while i < n:  # the units of the first chain: the clusters
        start[k] = i
        j = i + 1
        while j < n and v[j] == v[i]:
            j += 1
        k += 1
        i = j
    start[k] = n
    for j in range(n + 1):
        q0[j] = q[j]
    lam, tv = prox
    keep_v, keep_q = keep
    spent[0] = 0
    spent[1] = 0
    spent[2] = 0
    broken = 0  # layers in plugs that broke
    for chains in range(1, ROUNDS + 1):
        for c in range(k):  # the chain: each unit one layer of its mass, at its velocity
            a = start[c]
            mass = 0.0
            for i in range(a, start[c + 1]):
                mass += m[i]
            rm[c] = mass
            rv[c] = v[a]
            rold[c] = v[a]
        for c in range(k + 1):  # its interfaces, from the forces known at each boundary
            at = start[c]
            rcs[c] = cs[at]
            rc2[c] = c2[at]
            rus[c] = us[at]
            rq[c] = q[at]
        solved = mui_advance(rv[:k], gz, (rm[:k], (rcs[:k + 1], rc2[:k + 1], rus[:k + 1]), h),
                             plates, rq[:k + 1], y[:k], scratch, (lam[:k + 1], tv),
                             (keep_v[:k], keep_q[:k + 1]), rspent)
        spent[0] += rspent[0]
        spent[1] = max(spent[1], rspent[1])
        spent[2] += rspent[2]
        if not solved:  # the chain did not solve: the whole step, from the last forces
            for j in range(n + 1):
                q[j] = q0[j]
            broken = n
            break
        holds = True
        kk = 0  # the next chain's units, in ``after``
        for c in range(k):
            a = start[c]
            b = start[c + 1]
            accel = (rv[c] - (rold[c] + h * gz)) / h  # (v_i - y_i) / h, the same in the plug
            q[a] = rq[c]
            held = True
            for i in range(a, b - 1):  # the interfaces inside the plug
                q[i + 1] = q[i] + m[i] * accel
                inside = c2[i + 1] > cs[i + 1] and c2[i + 1] > 0.0
                held = held and inside and abs(q[i + 1]) <= cs[i + 1]
            if held:
                after[kk] = a
                kk += 1
            else:  # this plug breaks: opened into its layers, from the last forces inside
                broken += b - a
                for i in range(a, b):
                    after[kk] = i
                    kk += 1
                for i in range(a + 1, b):
                    q[i] = q0[i]
            holds = holds and held
        q[n] = rq[k]
        if holds:
            for c in range(k):
                for i in range(start[c], start[c + 1]):
                    v[i] = rv[c]
            memo[1] = 0
            memo[2] = chains
            return True
        if broken > BREAK_SHARE * n:
            break
        after[kk] = n
        start, after = after, start
        k = kk
    if broken > BREAK_SHARE * n:  # much of the stack shears anew: collapse less often
        memo[1] = min(memo[1] + 1, 7)
        memo[0] = (1 << (memo[1] - 1)) - 1
    done = mui_advance(v, gz, system, plates, q, y, scratch, prox, keep, rspent)
    spent[0] += rspent[0]
    spent[1] = max(spent[1], rspent[1])
    spent[2] += rspent[2]
    return done
