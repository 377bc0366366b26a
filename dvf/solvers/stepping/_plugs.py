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
step's solution (the solve has one). "Within its bound" is the whole solve's own test
of a stuck interface (:func:`._mui._holds`): the slip the force drives is within the
solve's tolerance of the plug's speed.

Where some force inside a plug is beyond that, the plug breaks in the step: it is
opened into its layers (each force inside its rebuilt one put within its static bound,
its boundaries' the chain's) and the chain solved again, the plugs that held still one
unit each, until every unit left holds. A later chain starts from these forces as they
are, with no warm start (:func:`._mui.mui_step`): they solve the last chain but where
plugs opened, so its Newton iterations stay near those plugs. A step where plugs
holding much of the stack break is solved whole.

Not every plug over its bound breaks: a plug that meets slowly slipping neighbours at
both edges (creeping boundaries, slips of a few times the tolerance) has every rebuilt
force a hair over its bound, because a rigid plug carries its boundary force all
through. The whole solve finds it rigid but for a thin layer at each edge, where the
slip decays by a factor ``r`` a layer into the plug (``r + 1/r = 2 + kappa``, ``kappa =
g'(mu_s P) m / h``, from the slip law's slope at its kink and each layer's momentum).
Such a plug (every force inside over, by at most :data:`CREEP` times the tolerance) is
cut on the first chain instead: the layers within :func:`_depth` of each edge, where
the slip decays below the tolerance, are opened, and the rest stays one unit. Where the
rest is over its bound again on a later chain by more than a hair (below), its excess
is its own, not its edges': it breaks as above.

Between chains, a unit that held keeps its mass, and where the next chain gives it the
same velocity and boundary forces (bit for bit) it holds again without its inside
being rebuilt: each later chain costs what changed, not the whole stack. Where they
moved, its inside is rebuilt and tested again, with one allowance: the chain solves
its boundary forces to its tolerance, and the forces rebuilt inside inherit that error,
so on a later chain a plug holds while every force inside drives a slip within
:data:`HAIR` times the tolerance. Opened instead, such plugs form again as one plug,
exactly (docs/solvers.md, "mu(I) steps", has the count); opening them costs a chain,
and where they hold half the stack, the whole step. On the first chain the test stays
exact: there, plugs over by a hair that broke do not all form again.
"""

import numpy as np

from ...jit import jit
from ._mui import TOL, _attempt, _slip, mui_advance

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
#: a plug whose every rebuilt force inside is over its bound, by a slip of at most this
#: many times the solve's tolerance, creeps at its edges and is cut there (the module's
#: text); over it, it breaks. It lies between the two: creeping boundaries drive a few
#: times the tolerance, plugs that break in earnest orders of magnitude more.
CREEP = 100.0
#: on a later chain a plug holds while every rebuilt force inside drives a slip within
#: this many times the tolerance, the error its boundary forces carry from the chain's
#: solve (the module's text)
HAIR = 4.0


@jit
def _depth(worst, m, u, cs, c2, h):
    """Layers from a creeping edge within which the slip decays from ``worst`` times the
    tolerance to below it: ``1 + ceil(ln(worst) / ln(1/r))``, ``r`` the decay a layer
    (the module's text) for a layer of mass ``m`` at an interface of law ``(cs, c2,
    u)``; beyond any plug (a huge number) where ``r`` is 1 to rounding. ``ln(1/r)`` is
    ``log1p(kappa/2 + sqrt(kappa (1 + kappa/4)))``, the larger root of ``r + 1/r = 2 +
    kappa`` taken so that neither a tiny nor a huge ``kappa`` cancels."""
    kappa = u / (c2 - cs) * m / h
    rate = np.log1p(0.5 * kappa + np.sqrt(kappa * (1.0 + 0.25 * kappa)))  # ln(1/r)
    if not rate > 0.0:  # 0, or NaN
        return np.int64(1) << 62
    return np.int64(1 + min(np.ceil(np.log(worst) / rate), 2.0 ** 62))


@jit
def _again(v, gz, system, plates, q, y, scratch, prox, spent):
    """A later chain of a step, in place as :func:`._mui.mui_advance` but from its start
    forces as they are (no warm start: they solve the last chain but where plugs
    opened) and with no substeps (a chain that does not solve is left for the whole
    step). Whether it solved."""
    _, _, h = system
    for i in range(v.shape[0]):
        y[i] = v[i] + h * gz
    spent[0] = 0
    spent[1] = 0
    spent[2] = 0
    return _attempt(y, system, plates, q, v, scratch, prox, spent, np.bool_(False))


@jit
def plug_work(n, memo):
    """The work arrays of :func:`mui_collapsed` for a stack of ``n`` layers (``n = 0``:
    a constant-friction run's, empty), with ``memo`` (3 integers) its memory between
    steps. The chain is kept by unit, in the order of the stack: its first layer, mass,
    velocity at the step's start, the laws and forces at its left boundary, and the
    velocity and boundary forces it last held with (NaN: not checked yet), so that a
    later chain is built from the last one without a pass over the layers; and per
    interface, the step in which a plug around it broke (``units``' fourth array, with
    the step counter)."""
    units = (np.empty(n), np.empty(n), np.empty(n), np.zeros(n + 1, np.int64),
             np.zeros(1, np.int64))
    return (np.empty(n), np.empty(n), np.empty(n), np.empty(n + 1), np.empty(n + 1),
            np.empty(n + 1), np.empty(n + 1), np.empty(n + 1), np.empty(n + 1, np.int64),
            np.empty(n + 1, np.int64), np.zeros(3, np.int64), units, memo)


@jit
def _next_chain(k, kk, start, after, red_chain, law, q, m):
    """The next chain in place from this one (``k`` units at ``start``) and the units it
    is cut into (``kk`` at ``after``, each a unit of this chain or a part of one): a unit
    kept as it is copies its entries, a part takes the laws and forces at its first layer
    (the rebuilt or put-within-bound force there; the chain's own at the unit's first)
    and its mass summed from the layers. From the last unit back, as no unit's new index
    is below its old one."""
    rm, rold, rcs, rc2, rus, rq, uv, uql, uqr = red_chain
    cs, c2, us = law
    rcs[kk] = rcs[k]
    rc2[kk] = rc2[k]
    rus[kk] = rus[k]
    rq[kk] = rq[k]
    c = k - 1
    for p in range(kk - 1, -1, -1):
        a = after[p]
        b = after[p + 1]
        while start[c] > a:
            c -= 1
        if a == start[c] and b == start[c + 1]:  # kept: its entries as they are
            rm[p] = rm[c]
            rold[p] = rold[c]
            rcs[p] = rcs[c]
            rc2[p] = rc2[c]
            rus[p] = rus[c]
            rq[p] = rq[c]
            uv[p] = uv[c]
            uql[p] = uql[c]
            uqr[p] = uqr[c]
            continue
        # a part of unit c (read before it is written: p == c only for its first part)
        rq[p] = rq[c] if a == start[c] else q[a]
        rold[p] = rold[c]
        rcs[p] = cs[a]
        rc2[p] = c2[a]
        rus[p] = us[a]
        mass = 0.0
        for i in range(a, b):
            mass += m[i]
        rm[p] = mass
        uv[p] = np.nan


@jit
def mui_collapsed(v, gz, system, plates, q, y, scratch, prox, keep, spent, red):
    """One implicit mu(I) step in place, as :func:`._mui.mui_advance` (the same arguments,
    and ``red``: :func:`plug_work`'s arrays), solved first on the chain of plugs. Where
    some plugs break they are opened into their layers (those that creep at both edges,
    on the first chain: the layers near their edges) and the chain solved again (at
    most :data:`ROUNDS` times); where the plugs that break hold many layers
    (:data:`BREAK_SHARE`), the step is solved whole from the forces the chains left
    (inside the plugs that broke, the last step's), or where a chain does not solve,
    from the last step's forces; and the collapse left out for a while after large breaks
    (``memo``: the steps still to leave out, the large breaks in a row, and the chains
    this step was solved on: 1 where the first held, up to :data:`ROUNDS` after plugs
    were opened, 0 where it was solved whole). Whether it solved."""
    m, law, h = system
    cs, c2, us = law
    rm, rv, rold, rcs, rc2, rus, rq, q0, start, after, rspent, units, memo = red
    uv, uql, uqr, opened, stamp = units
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
    k = 0
    i = 0
    while i < n:  # the units of the first chain, the clusters, in one pass
        start[k] = i
        mass = m[i]
        j = i + 1
        while j < n and v[j] == v[i]:
            mass += m[j]
            j += 1
        rm[k] = mass
        rold[k] = v[i]
        rcs[k] = cs[i]
        rc2[k] = c2[i]
        rus[k] = us[i]
        rq[k] = q[i]
        uv[k] = np.nan
        k += 1
        i = j
        if k > COLLAPSE_SHARE * n:  # as many clusters as that: no collapse
            return mui_advance(v, gz, system, plates, q, y, scratch, prox, keep, spent)
    start[k] = n
    rcs[k] = cs[n]
    rc2[k] = c2[n]
    rus[k] = us[n]
    rq[k] = q[n]
    for j in range(n + 1):
        q0[j] = q[j]
    lam, tv = prox
    keep_v, keep_q = keep
    spent[0] = 0
    spent[1] = 0
    spent[2] = 0
    broken = 0  # layers in plugs that broke
    stamp[0] += 1
    now = stamp[0]
    solved = True
    for chains in range(1, ROUNDS + 1):
        for c in range(k):  # each unit one layer of its mass, from its velocity
            rv[c] = rold[c]
        chain = (rm[:k], (rcs[:k + 1], rc2[:k + 1], rus[:k + 1]), h)
        if chains == 1:
            solved = mui_advance(rv[:k], gz, chain, plates, rq[:k + 1], y[:k], scratch,
                                 (lam[:k + 1], tv), (keep_v[:k], keep_q[:k + 1]), rspent)
        else:
            solved = _again(rv[:k], gz, chain, plates, rq[:k + 1], y[:k], scratch,
                            (lam[:k + 1], tv), rspent)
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
            if uv[c] == rv[c] and uql[c] == rq[c] and uqr[c] == rq[c + 1]:
                after[kk] = a  # it held on the last chain as it moves now: inside unchanged
                kk += 1
                continue
            accel = (rv[c] - (rold[c] + h * gz)) / h  # (v_i - y_i) / h, the same in the plug
            tol = TOL * max(abs(rold[c] + h * gz), abs(rv[c]))  # the speeds, as in _holds
            first = -1  # the first and last interface inside over its bound, the most over
            last = -1
            worst = 0.0
            qj = rq[c]  # the force at each interface in turn, kept in a register (read
            # back from q, each force would wait on the store of the one before)
            for i in range(a, b - 1):  # the interfaces inside the plug
                j = i + 1
                qj = qj + m[i] * accel
                q[j] = qj
                over = np.inf  # no friction inside, or a force at mu_2 P or beyond
                if abs(qj) <= cs[j] and c2[j] > cs[j]:
                    over = 0.0  # within its static bound: no slip (the common case, and
                    # no division)
                elif c2[j] > cs[j] and c2[j] > 0.0 and abs(qj) < c2[j]:
                    slip = abs(_slip(qj, cs[j], c2[j], us[j]))
                    over = 0.0 if slip <= tol else np.inf if tol == 0.0 else slip / tol
                if over > 1.0:
                    if first < 0:
                        first = j
                    last = j
                    worst = max(worst, over)
            # it holds; or, on a later chain, it is over its bound by a hair only, which the
            # chain's own tolerance on its boundary forces accounts for
            if first < 0 or (chains > 1 and worst <= HAIR):
                after[kk] = a
                kk += 1
                uv[c] = rv[c]
                uql[c] = rq[c]
                uqr[c] = rq[c + 1]
                continue
            holds = False
            if worst <= CREEP and chains == 1 and first == a + 1 and last == b - 1:
                lo = first + _depth(worst, m[first], us[first], cs[first], c2[first], h) - 1
                hi = last - _depth(worst, m[last - 1], us[last], cs[last], c2[last], h) + 1
                if lo < hi:  # it creeps: the layers near its edges opened, the rest a unit
                    after[kk] = a
                    kk += 1
                    for s in range(first, lo + 1):
                        after[kk] = s
                        kk += 1
                    for s in range(hi, last + 1):
                        after[kk] = s
                        kk += 1
                    continue
            # it breaks: opened into its layers, each force inside from its rebuilt one put
            # within its static bound (where the rigid plug leaves it over, at the bound)
            broken += b - a
            for i in range(a, b):
                after[kk] = i
                kk += 1
            for i in range(a + 1, b):
                q[i] = min(max(q[i], -cs[i]), cs[i])
                opened[i] = now
        if holds:
            for c in range(k):  # the plugs' velocities and the forces at their boundaries
                q[start[c]] = rq[c]
                for i in range(start[c], start[c + 1]):
                    v[i] = rv[c]
            q[n] = rq[k]
            memo[1] = 0
            memo[2] = chains
            return True
        if broken > BREAK_SHARE * n:
            break
        after[kk] = n
        _next_chain(np.int64(k), np.int64(kk), start, after,
                    (rm, rold, rcs, rc2, rus, rq, uv, uql, uqr), law, q, m)
        start, after = after, start
        k = kk
    if solved:  # the forces at the boundaries of the last chain's units
        for c in range(k + 1):
            q[start[c]] = rq[c]
    if broken > BREAK_SHARE * n:  # much of the stack shears anew: collapse less often
        memo[1] = min(memo[1] + 1, 7)
        memo[0] = (1 << (memo[1] - 1)) - 1
    # the whole step starts from the forces the chains leave, but inside the plugs that
    # broke from the last step's: where the slip law is steep (mu(I) close to mu_s), the
    # whole solve often does not finish from the chains' forces there (whose start put
    # them at their static bounds where the rigid plug was over)
    for j in range(n + 1):
        if opened[j] == now:
            q[j] = q0[j]
    done = mui_advance(v, gz, system, plates, q, y, scratch, prox, keep, rspent)
    spent[0] += rspent[0]
    spent[1] = max(spent[1], rspent[1])
    spent[2] += rspent[2]
    return done
