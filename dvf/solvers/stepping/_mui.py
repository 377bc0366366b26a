"""One implicit step with rate-dependent friction mu(I) (``docs/model.md``, "Rate-dependent
friction"): a damped semismooth Newton method on the interface forces, O(N) an
iteration.

The step minimises ``sum m_i/2 (v_i - y_i)^2 + h sum_j Phi_j(s_j)`` over the velocities,
``s_j`` the slip across interface ``j`` and ``Phi_j`` convex with the static threshold
``cs_j = mu_s P_j`` as its kink at 0 and slope ``P_j mu_j(I)`` beyond. Its dual in the
forces ``q_j`` is smooth and strictly convex on the box ``|q_j| < c2_j = mu_2 P_j``:

    E(q) = sum_j G_j(q_j) + 1/(2h) sum_i m_i v_i(q)^2,
    v_i(q) = y_i + (h / m_i) (q_(i+1) - q_i)        (0-based layers, interfaces 0..N),

``G_j' = g_j``, the slip that force ``q`` drives: 0 while ``|q| <= cs`` (stuck), else
``sign(q) u (|q| - cs) / (c2 - |q|)`` with ``u = i_0 sqrt(P / rho)``. Its gradient is
``g(q) - s(q)`` and its Hessian ``diag(g'(q)) + h D M^-1 D^T``, tridiagonal and positive
definite: each Newton step is one O(N) tridiagonal solve, and a backtracking (Armijo)
line search that keeps ``|q| < c2`` makes the iteration converge from any start (E is
strictly convex with its level sets inside the box); near the solution the step is
Newton's on a piecewise-smooth gradient and converges superlinearly once the stuck
set has settled. Stuck interfaces then get exactly equal velocities (each cluster its
momentum-weighted velocity), so plugs are exact as in the constant-friction step.

Every iteration is over blocks around the interfaces still unsolved (at the first,
typically all of them), with the others frozen (:func:`_blocks`), each block with its
own line search. Blocks are separated by frozen interfaces, so E splits into one
independent part per block and each block's step lowers E; every unsolved interface
is in a block, so the convergence argument above holds as it is. The work of a step
then follows the interfaces that need it: a few hard regions no longer make every
interface iterate, nor every plug beside them (the interfaces iterated a step are
flat in N on white noise, docs/model.md), while the count of iterations, set by the
hardest region, grows with N. A step that does not solve is retried
(:func:`mui_advance`).

The hot loops read arrays directly and call scalar helpers only. A block's Newton
iteration (:func:`_newton`, with its direction :func:`_direction`) is inlined into
:func:`mui_step`'s loop: numba passes each array as its whole descriptor, some 70
words a call, and most blocks are a dozen interfaces. Inlined array arguments cost
numba's reference counting on each, which the views without owners there make a test
of a null pointer.

Arguments travel packed by role, as in the event kernel (no function takes more
than 10): ``system = (m, law, h)`` (masses, the friction law ``law = (cs, c2, us)``:
static capacities, the rate capacities ``c2`` and slip scales, and the step ``h``),
``plates = (rough_a, rough_b)``, ``scratch = (work, segs)``, ``prox = (lam, tv)``
(the constant-friction prox's weights and work arrays) and ``keep = (keep_v,
keep_q)`` (the step's start, kept for a retry).
"""

import numpy as np

from ...jit import jit, jit_inline, unmanaged
from ._tv import tv_prox

#: the step is solved when every slip equation holds to this, relative to the velocity
#: scale at its interface (the largest of its two layers' velocities, before and after)
TOL = 1e-10
#: where the slip law is extremely steep (i_0 of 10^6 and more) even the float64 rounding
#: of a force drives more slip than TOL allows: a step is then solved once its forces
#: are within this of exact, relative to mu_2 P (about 500 ulps)
FORCE_ROUNDING = 1e-13
#: Newton iterations allowed a step (the solve stops with an error past them)
MAX_ITER = 100
#: a block of a later iteration reaches this many interfaces beyond each unsolved one
REACH = 4
#: a Newton step moves a force at most this share of its way to the box edge mu_2 P
BOX_STEP = 0.5
#: a line search that ends below this step length tries the other side of the kinks
#: its step crosses (:func:`_newton`)
RESCUE = 1e-3
#: a step that does not solve is retried in up to this many equal substeps (2, 4, ...)
SPLIT_MAX = 64
#: iterations a step may take past :data:`MAX_ITER` while it snaps forces just past their
#: static bound back onto it (:func:`_snap`), and how far past (relative to mu_2 P)
SNAP_ITER, SNAP_REACH = 20, 1e-8
#: a step starts from the constant-friction step warm (:func:`_prox_start`) where the last
#: step's forces leave more than this share of the interfaces to iterate at once
WARM_SHARE = 0.15
#: rows of the float work array of :func:`mui_step` (each N+2 long)
N_WORK = 15


@jit_inline
def _slip(q, cs, c2, u):
    a = abs(q)
    s = u * max(a - cs, 0.0) / (c2 - a)  # 0 where stuck (no branch: stuck and sliding
    return np.copysign(s, q)             # interfaces alternate unpredictably)


@jit_inline
def _g_change(a, b, cs, c2, u):
    """``G(b) - G(a)`` for force sizes ``a, b < c2``, without cancellation: ``G(x) = u ((c2
    - cs) ln((c2 - cs) / (c2 - x)) - (x - cs))`` above ``cs``, 0 below."""
    if a <= cs and b <= cs:
        return 0.0
    w = c2 - cs
    if a > cs and b > cs:
        return u * (w * np.log1p((b - a) / (c2 - b)) - (b - a))
    if b > cs:
        return u * (w * np.log(w / (c2 - b)) - (b - cs))
    return -u * (w * np.log(w / (c2 - a)) - (a - cs))


@jit_inline
def _g_bound(a, b, cs, c2, u):
    """An upper bound on ``G(b) - G(a)`` for force sizes ``a, b < c2`` without a logarithm:
    ``g(b) (b - a)``, G being convex."""
    return u * max(b - cs, 0.0) / (c2 - b) * (b - a)


@jit_inline
def _g_prime(a, cs, c2, u):
    """``g'`` at force size ``a``: 0 where stuck, the slip law's slope beyond ``cs``."""
    w = c2 - a
    g = u * (c2 - cs) / (w * w)
    return g if a > cs else 0.0


@jit_inline
def _bad(fj, a, cs, c2, u, scale, k):
    """How far a slip equation is from solved: its residual ``fj`` over what is asked of
    it, :data:`TOL` of the velocity ``scale`` at the interface (the largest of its two
    layers' velocities, before and after the step) or the slip that an error of
    :data:`FORCE_ROUNDING` x ``mu_2 P`` in the force (size ``a``) drives, whichever is
    larger (the latter only where the slip law is extremely steep: at the slope of the
    sliding side where the force is within that error of its kink); ``k`` is the
    interface's diagonal of ``h D M^-1 D^T``. At most 1: solved."""
    r = FORCE_ROUNDING * c2
    gp = _g_prime(a, cs, c2, u) if a < c2 else 0.0
    if cs - r < a <= cs:
        gp = u / (c2 - cs)
    return abs(fj) / (TOL * scale + r * (gp + k))


@jit_inline
def _open(fj, a, cs, c2, u, scale, k):
    """:func:`_bad` over 1 (unsolved), without its divisions: both sides of its ratio
    multiplied by the positive denominator of the slip law's slope."""
    r = FORCE_ROUNDING * c2
    ask = TOL * scale + r * k
    e = abs(fj)
    # one comparison, its factors chosen by the case (no branch: stuck and sliding
    # interfaces alternate unpredictably): sliding, ``w = (c2 - a)^2`` and the slope's
    # numerator; just below the kink, ``w = c2 - cs`` and 1; stuck, 1 and 0 (``e > ask``)
    sliding = cs < a < c2
    near = cs - r < a <= cs
    wk = c2 - cs
    w = (c2 - a) * (c2 - a) if sliding else wk if near else 1.0
    g = wk if sliding else 1.0 if near else 0.0
    return e * w > ask * w + r * u * g


@jit_inline
def _holds(on, qj, cs, c2, u, scale):
    """An interface is stuck: active (``on``), and the slip its force ``qj`` drives within
    the solve tolerance, :data:`TOL` of its velocity ``scale``."""
    return on != 0.0 and abs(_slip(qj, cs, c2, u)) <= TOL * scale


@jit
def _unsolved(q, f, sv, kk, law, active, a, b):
    """The worst of :func:`_bad` over interfaces ``a..b`` (``sv[j], sv[j + 1]``: the
    velocity sizes of the layers beside interface ``j``, 0 beyond the plates)."""
    cs, c2, us = law
    worst = 0.0
    for j in range(max(a, 0), min(b, cs.shape[0] - 1) + 1):
        if active[j]:
            worst = max(worst, _bad(f[j], abs(q[j]), cs[j], c2[j], us[j],
                                    max(sv[j], sv[j + 1]), kk[j]))
    return worst


@jit
def _residual(q, y, system, rows, v, sv, f, a, b):
    """After a change of ``q`` at interfaces ``a..b``: the velocities ``v(q)`` of the
    layers they touch (and their sizes ``sv``, see :func:`_unsolved`) and the residual
    ``f = g(q) - s(q)`` (0 where inactive) of every interface those layers touch, and
    there whether it is unsolved (:func:`_open`: 1, else 0) in ``rows = (active, hm, kk,
    flag)``, unless ``flag`` is empty (``hm``: h over each layer's mass)."""
    m, law, h = system
    cs, c2, us = law
    active, hm, kk, flag = rows
    flagging = flag.shape[0] > 0
    n = y.shape[0]
    lo = max(a - 1, 0)
    hi = min(b, n - 1)
    last = min(b + 1, n)
    # one pass: layer i's velocity, then interface i (between layers i - 1 and i), which
    # it completes; the interface past the last layer updated after it
    for j in range(lo, last + 1):
        if j <= hi:
            v[j] = y[j] + hm[j] * (q[j + 1] - q[j])
            sv[j + 1] = max(abs(y[j]), abs(v[j]))
        if not active[j]:
            f[j] = 0.0
            if flagging:
                flag[j] = 0.0
            continue
        across = v[0] if j == 0 else -v[n - 1] if j == n else v[j] - v[j - 1]
        fj = _slip(q[j], cs[j], c2[j], us[j]) - across
        f[j] = fj
        if flagging:
            scale = max(sv[j], sv[j + 1])
            flag[j] = 1.0 if _open(fj, abs(q[j]), cs[j], c2[j], us[j], scale, kk[j]) else 0.0


@jit
def _energy_change(q, d, t, v, system, hm, active, a, b):
    """``E(q + t d) - E(q)`` where ``d`` moves only interfaces ``a..b``, computed as a sum of
    small terms (E itself is large next to its changes near the solution, so differencing
    two values of E would lose them); ``v`` are the velocities at ``q``, ``hm`` h over
    each layer's mass. +inf outside the box."""
    _, law, _ = system
    cs, c2, us = law
    n = v.shape[0]
    de = 0.0
    for j in range(a, b + 1):
        if not active[j]:
            continue
        x = abs(q[j] + t * d[j])
        if x >= c2[j]:
            return np.inf
        de += _g_change(abs(q[j]), x, cs[j], c2[j], us[j])
    for i in range(max(a - 1, 0), min(b, n - 1) + 1):  # the layers these interfaces touch
        lo = d[i] if i >= a else 0.0
        hi = d[i + 1] if i + 1 <= b else 0.0
        dd = t * (hi - lo)  # m_i dv_i / h
        de += dd * (v[i] + 0.5 * hm[i] * dd)
    return de


@jit
def _blocks(flag, n, cand, ncand, out):
    """The blocks of the next iteration: every unsolved interface within the ``ncand``
    candidate ranges ``cand[0, k]..cand[1, k]`` (sorted, disjoint; the last blocks with
    one interface beyond each end) with :data:`REACH` interfaces on each side (more where
    the last blocks leaked). A block may end inside a plug: the frozen interface there
    is a candidate of the next iteration, and unsolved once the block's change reaches
    it, so a change travels through a long plug as through a run that slides at its
    static bound, with a reach that doubles. Blocks are separated by at least one frozen
    interface, so they are independent: written to ``out`` (sorted), their number
    returned."""
    count = 0
    hi_cur = -2
    for k in range(ncand):
        first = cand[0, k]
        last = cand[1, k]
        for j in range(max(first, 0), min(last, n) + 1):
            if flag[j] == 0.0:
                continue
            # just outside the last blocks (the candidates' end points): their change has
            # leaked out, as it does along a run of interfaces that slide at their static
            # bound; reaching as far again as they did makes such a run take a number of
            # iterations that grows with the log of its length, not with its length
            reach = REACH if first < j < last else max(REACH, last - first + 1)
            if j + reach <= hi_cur:
                continue  # already inside the current block
            lo = max(j - reach, 0)
            hi = min(j + reach, n)
            if lo <= hi_cur + 1 and count > 0:
                hi_cur = max(hi_cur, hi)
                out[1, count - 1] = hi_cur
            else:
                out[0, count] = lo
                out[1, count] = hi
                count += 1
                hi_cur = hi
    return count


@jit_inline
def _direction(a, b, system, active, q, f, v, work):
    """The Newton direction on interfaces ``a..b`` (the others frozen) into ``work[3]``;
    returns its slope ``f . d`` and an upper bound on E's change along it at step length
    1 (+inf where not worked out: the interface terms :func:`_g_bound`, the layer terms
    exact, as in :func:`_energy_change`). Where ``work[11]`` is 1 an interface takes the
    slip law's slope from the other side of its static bound (see :func:`_newton`); ``v``
    are the velocities at ``q``."""
    _, law, _ = system
    cs, c2, us = law
    kk, d, diag, sub, qt = work[1], work[3], work[4], work[5], work[6]
    other, hm = work[11], work[13]
    # the Hessian block diag(g') + h D M^-1 D^T over the active interfaces, eliminated as
    # it is built (one pass): Thomas on a symmetric tridiagonal, sub[j] coupling j-1 and
    # j; diag keeps the reciprocal of each pivot, so that the backward pass multiplies
    # (one division an interface)
    inv = 0.0
    for j in range(a, b + 1):
        if not active[j]:
            dj = 1.0
            sub[j] = 0.0
            d[j] = 0.0
        else:
            gp = _g_prime(abs(q[j]), cs[j], c2[j], us[j])
            if other[j] != 0.0:
                gp = 0.0 if abs(q[j]) > cs[j] else us[j] / (c2[j] - cs[j])
            # between two rough plates the forces of a fully stuck stack are determined
            # only up to a common shift (h D M^-1 D^T has the null vector 1, and the
            # residual has no component along it): a tiny diagonal keeps the solve regular
            dj = max(gp, 1e-12 * kk[j]) + kk[j]
            # coupling to interface j - 1 (through layer j - 1)
            sub[j] = -hm[j - 1] if (j > a and active[j - 1]) else 0.0
            d[j] = -f[j]
        if j > a:
            r = sub[j] * inv
            inv = 1.0 / (dj - r * sub[j])
            d[j] -= r * d[j - 1]
        else:
            inv = 1.0 / dj
        diag[j] = inv
    # backward, each force's step cut to at most BOX_STEP of its way to the box edge mu_2
    # P (into d; the uncut step into qt: a cut direction is used only while it still
    # descends), with the slopes of both and, for the cut one, the bound on E's change
    # at step length 1, in the same pass (so that a full step costs no pass of its own)
    n = v.shape[0]
    slope = 0.0
    cut = 0.0
    bound = 0.0
    nxt = 0.0  # the uncut step of interface j + 1
    dn = 0.0  # the cut step of interface j + 1
    for j in range(b, a - 1, -1):
        dj = d[j] * diag[j] if j == b else (d[j] - sub[j + 1] * nxt) * diag[j]
        nxt = dj
        qt[j] = dj
        cj = dj
        if active[j]:
            aq = abs(q[j])
            lim = aq + BOX_STEP * (c2[j] - aq)
            x = q[j] + dj
            # (a select, not a branch: far from the solution cut and uncut steps mix)
            cj = np.copysign(lim, x) - q[j] if abs(x) > lim else dj
            bound += _g_bound(aq, abs(q[j] + cj), cs[j], c2[j], us[j])
        d[j] = cj
        slope += f[j] * dj
        cut += f[j] * cj
        if j < n:  # layer j, between interfaces j and j + 1
            dd = (dn if j < b else 0.0) - cj  # m_j dv_j / h
            bound += dd * (v[j] + 0.5 * hm[j] * dd)
        dn = cj
    if a > 0:  # layer a - 1, moved by interface a alone
        bound += dn * (v[a - 1] + 0.5 * hm[a - 1] * dn)
    if cut < 0.0:
        return cut, bound
    for j in range(a, b + 1):
        d[j] = qt[j]
    return slope, np.inf


@jit
def _search(a, b, slope, bound, y, system, active, q, v, f, work):
    """Backtracking line search on E along ``work[3]`` from 1, staying inside the box:
    the step length and E's change there. ``bound``: an upper bound on E's change at 1
    (:func:`_direction`); where it meets the search's condition, so does E's change, and
    the full step is taken without working E's change out (its logarithms)."""
    m, law, h = system
    n = y.shape[0]
    kk, sv, d = work[1], work[2], work[3]
    qt, ft, vt, svt = work[6], work[7], work[8, :n], work[9]
    # E's rounding and how unsolved the block is now, both wanted only once the full
    # step fails (most searches take it): worked out then, once
    measured = False
    now = 0.0
    noise = 0.0
    t = 1.0
    if bound <= 1e-4 * slope:
        return t, bound
    for _ in range(80):
        de = _energy_change(q, d, t, v, system, work[13], active, a, b)
        if de <= 1e-4 * t * slope:
            break
        if not measured:
            measured = True
            now = _unsolved(q, f, sv, kk, law, active, a - 1, b + 1)
            for i in range(max(a - 1, 0), min(b, n - 1) + 1):
                noise += m[i] * v[i] * v[i]
            noise *= 1e-14 / h
        # across a kink of the slip law, or where E's changes are down to its rounding,
        # a step that leaves E unchanged to rounding and brings the equations closer to
        # solved is taken (it cannot cycle: each such step lowers that measure)
        if de <= noise:
            for j in range(max(a - 1, 0), min(b + 1, n) + 1):
                qt[j] = q[j] + t * d[j] if a <= j <= b else q[j]
                svt[j] = sv[j]
            svt[min(b + 2, n + 1)] = sv[min(b + 2, n + 1)]
            for i in range(max(a - 2, 0), min(b + 1, n - 1) + 1):
                vt[i] = v[i]
            trial = (active, work[13], kk, work[14, :0])  # no flags: a trial point
            _residual(qt, y, system, trial, vt, svt, ft, a, b)
            if _unsolved(qt, ft, svt, kk, law, active, a - 1, b + 1) < now:
                break
        t *= 0.5
    return t, de


@jit_inline
def _newton(a, b, y, system, active, q, v, f, work):
    """One damped Newton iteration on interfaces ``a..b`` with the others frozen; updates
    ``q`` there and ``v``, ``f`` where they change (:func:`_residual`).

    At a kink of the slip law (a force at its static bound) the Newton model of one side
    can say little about the other: a force just above ``mu_s P`` that must stick, seen
    with the steep slope of the sliding side, asks for a step too small to get there.
    When the line search stalls below :data:`RESCUE`, the interfaces whose full step
    crosses their kink take the slope of the side they cross to (0 or the slope just
    past the kink, both in the generalised Jacobian there), and that direction is taken
    if it lowers E more."""
    _, law, _ = system
    cs, _, _ = law
    d, other, saved = work[3], work[11], work[12]
    # (``other`` is 0 outside a rescue)
    slope, bound = _direction(a, b, system, active, q, f, v, work)
    # the full step, where the bound says so, without the call (most blocks are a dozen
    # interfaces, whose arithmetic costs about what a call does)
    t, de = (1.0, bound) if bound <= 1e-4 * slope else \
        _search(a, b, slope, bound, y, system, active, q, v, f, work)
    if t < RESCUE:
        crossed = False
        for j in range(a, b + 1):
            saved[j] = d[j]
            if active[j] and (abs(q[j]) - cs[j]) * (abs(q[j] + d[j]) - cs[j]) <= 0.0 \
                    and abs(q[j] + d[j]) != abs(q[j]):
                other[j] = 1.0
                crossed = True
        if crossed:
            slope2, bound2 = _direction(a, b, system, active, q, f, v, work)
            t2, de2 = _search(a, b, slope2, bound2, y, system, active, q, v, f, work)
            if slope2 < 0.0 and de2 < de:
                t = t2
            else:
                for j in range(a, b + 1):
                    d[j] = saved[j]
            for j in range(a, b + 1):
                other[j] = 0.0
    for j in range(a, b + 1):
        q[j] += t * d[j]
    _residual(q, y, system, (active, work[13], work[1], work[14]), v, work[2], f, a, b)


@jit_inline
def _near_kink(qj, fj, cs, c2, u, scale, k):
    """An unsolved interface whose force is past its static bound by at most
    :data:`SNAP_REACH` x mu_2 P."""
    a = abs(qj)
    return cs < a <= cs + SNAP_REACH * c2 and _bad(fj, a, cs, c2, u, scale, k) > 1.0


@jit
def _snaps(q, f, sv, kk, law, active, blocks, nb):
    """Whether an interface of the ``nb`` blocks is unsolved just past its kink (see
    :func:`_snap`)."""
    cs, c2, us = law
    for k in range(nb):
        for j in range(blocks[0, k], blocks[1, k] + 1):
            if active[j] and _near_kink(q[j], f[j], cs[j], c2[j], us[j],
                                        max(sv[j], sv[j + 1]), kk[j]):
                return True
    return False


@jit
def _snap(a, b, y, system, active, q, v, f, work):
    """Past :data:`MAX_ITER`: each unsolved interface of ``a..b`` whose force is just past
    its static bound (:func:`_near_kink`) is put on the bound, where that leaves its slip
    equation nearer solved.

    Where the slip law is steep and the step short (``h / m`` small beside its slope),
    two neighbouring interfaces at their bounds can trade a residual for ever: the
    Newton step that puts one on its bound moves the other past its own by 1e-9 of the
    force, through the weak coupling ``h D M^-1 D^T`` that the stuck side leaves in the
    Hessian, and E tells the two states apart only at its rounding. On the bound, such
    an interface's slip is 0 and its residual the slip across it, which that weak
    coupling leaves unchanged to 1e-14: solved."""
    _, law, _ = system
    cs, c2, us = law
    kk, sv = work[1], work[2]
    for j in range(a, b + 1):
        if not active[j]:
            continue
        scale = max(sv[j], sv[j + 1])
        if not _near_kink(q[j], f[j], cs[j], c2[j], us[j], scale, kk[j]):
            continue
        before = _bad(f[j], abs(q[j]), cs[j], c2[j], us[j], scale, kk[j])
        old = q[j]
        q[j] = cs[j] if old > 0.0 else -cs[j]
        _residual(q, y, system, (active, work[13], kk, work[14]), v, sv, f, j, j)
        if _bad(f[j], cs[j], cs[j], c2[j], us[j], max(sv[j], sv[j + 1]), kk[j]) >= before:
            q[j] = old
            _residual(q, y, system, (active, work[13], kk, work[14]), v, sv, f, j, j)


@jit
def _setup(y, system, plates, q, work):
    """Per interface: whether it has friction (``work[0]``, 1 or 0), its diagonal of ``h D
    M^-1 D^T`` (``work[1]``), and its start force in ``q`` kept strictly inside the box
    (:func:`_start_inside`)."""
    m, law, h = system
    cs, c2, _ = law
    rough_a, rough_b = plates
    n = y.shape[0]
    active, kk, hm = work[0], work[1], work[13]
    for i in range(n):
        hm[i] = h / m[i]
    for j in range(n + 1):
        kk[j] = (hm[j - 1] if j > 0 else 0.0) + (hm[j] if j < n else 0.0)
        on = c2[j] > cs[j] and c2[j] > 0.0
        if j == 0:
            on = on and rough_a
        elif j == n:
            on = on and rough_b
        active[j] = 1.0 if on else 0.0
    _start_inside(y, law, active, q)


@jit
def _start_inside(y, law, active, q):
    """The start forces ``q`` kept strictly inside the box: 0 where inactive, and where 0,
    the static bound in the direction of the free slip."""
    cs, c2, _ = law
    n = y.shape[0]
    for j in range(n + 1):
        if not active[j]:
            q[j] = 0.0
            continue
        if q[j] == 0.0:
            # no previous force (a member's first step): the static bound in the direction
            # of the free slip, where the constant-friction step would put it
            free = y[0] if j == 0 else -y[n - 1] if j == n else y[j] - y[j - 1]
            q[j] = cs[j] if free > 0.0 else -cs[j] if free < 0.0 else 0.0
        lim = c2[j] * (1.0 - 1e-9)  # a start strictly inside the box
        q[j] = min(max(q[j], -lim), lim)


@jit
def mui_step(y, system, plates, q, v, scratch, spent, prox, warm):
    """Solve one step: ``y`` the free velocities (``v_old + h g cos(tilt)``), ``m``
    masses, per interface ``cs = mu_s P``, ``c2 = mu_2 P``, ``us = i_0 sqrt(P / rho)``.
    ``q`` (length N+1) is the start (the last step's forces) and receives the forces;
    ``v`` receives the velocities. ``work``: an (N_WORK, N+2) float array, ``segs`` a
    (4, N+2) integer array; ``spent[2]`` (integers) gains the interfaces iterated, summed
    over the iterations. ``warm``: where the start leaves more than :data:`WARM_SHARE` of
    the interfaces to iterate, start instead from :func:`_prox_start` warm (``prox``: its
    work arrays). Returns the Newton iterations used (the most any interface took part
    in), or ``-1 - k`` after ``k`` iterations that did not solve it: :data:`MAX_ITER`,
    and up to :data:`SNAP_ITER` more while an unsolved force is just past its static
    bound, each followed by :func:`_snap` (a step solved within ``MAX_ITER`` never snaps).
    """
    # views without a counted owner (the caller holds the arrays for the call): every
    # block's Newton iteration passes them on and slices ``work``, and with no owner
    # those calls and slices update no reference counts
    y, q, v = unmanaged(y), unmanaged(q), unmanaged(v)
    m, law, h = system
    m = unmanaged(m)
    cs, c2, us = unmanaged(law[0]), unmanaged(law[1]), unmanaged(law[2])
    law = (cs, c2, us)
    system = (m, law, h)
    work, segs = unmanaged(scratch[0]), unmanaged(scratch[1])
    n = y.shape[0]
    active, kk, sv, f, hm, flag = work[0], work[1], work[2], work[10], work[13], work[14]
    rows = (active, hm, kk, flag)
    sv[0] = 0.0
    sv[n + 1] = 0.0
    for j in range(n + 2):
        work[11, j] = 0.0  # no interface takes the other side's slope (:func:`_newton`)
    _setup(y, system, plates, q, work)
    _residual(q, y, system, rows, v, sv, f, np.int64(0), n)  # int64: one copy
    cand = segs[:2]
    blocks = segs[2:]
    cand[0, 0] = -1  # every interface, none at the candidates' end points
    cand[1, 0] = n + 1
    ncand = np.int64(1)  # not a literal 1, which compiled _blocks a second time
    nb = _blocks(flag, n, cand, ncand, blocks)
    if warm:
        wide = 0
        for k in range(nb):
            wide += blocks[1, k] - blocks[0, k] + 1
        if wide > WARM_SHARE * (n + 1):
            _prox_start(y, system, plates, q, v, prox, np.bool_(True))
            _start_inside(y, law, active, q)
            _residual(q, y, system, rows, v, sv, f, np.int64(0), n)
            nb = _blocks(flag, n, cand, ncand, blocks)
    it = 0
    while True:
        if it > 0:
            nb = _blocks(flag, n, cand, ncand, blocks)
        if nb == 0:
            break
        if it >= MAX_ITER and (it >= MAX_ITER + SNAP_ITER
                               or not _snaps(q, f, sv, kk, law, active, blocks, nb)):
            return -1 - it
        it += 1
        for k in range(nb):
            spent[2] += blocks[1, k] - blocks[0, k] + 1
            _newton(blocks[0, k], blocks[1, k], y, system, active, q, v, f, work)
            if it > MAX_ITER:
                _snap(blocks[0, k], blocks[1, k], y, system, active, q, v, f, work)
        # next, look again where a residual changed: each block and one interface beyond
        ncand = 0
        for k in range(nb):
            lo = blocks[0, k] - 1
            hi = blocks[1, k] + 1
            if ncand > 0 and lo <= cand[1, ncand - 1]:
                cand[1, ncand - 1] = hi
            else:
                cand[0, ncand] = lo
                cand[1, ncand] = hi
                ncand += 1
    # exact plugs: a cluster of stuck interfaces moves with its momentum-weighted velocity
    # (zero where a stuck rough plate holds it)
    start = 0
    while start < n:
        end = start
        j = end + 1
        while j < n and _holds(active[j], q[j], cs[j], c2[j], us[j], max(sv[j], sv[j + 1])):
            end = j
            j += 1
        # (a plate interface is active only where that plate is rough)
        held = (start == 0 and _holds(active[0], q[0], cs[0], c2[0], us[0], sv[1])) or \
               (end == n - 1 and _holds(active[n], q[n], cs[n], c2[n], us[n], sv[n]))
        mom = 0.0
        mass = 0.0
        for i in range(start, end + 1):
            mom += m[i] * y[i]
            mass += m[i]
        vel = 0.0 if held else (mom + h * (q[end + 1] - q[start])) / mass
        for i in range(start, end + 1):
            v[i] = vel
        start = end + 1
    return it


@jit_inline
def _resisting(qj, cs, c2, warm):
    """The friction an interface resists with in :func:`_prox_start`: ``mu_s P``, or, warm,
    the size of its last force ``qj`` where that is larger (at most ``mu_2 P``)."""
    return max(cs, min(abs(qj), c2)) if warm else cs


@jit
def _prox_start(y, system, plates, q, v, prox, warm):
    """Start forces from an exact constant-friction step (into ``v``; ``lam`` and ``tv`` are
    :func:`._tv.tv_prox`'s weights and work arrays): its forces where it sticks, summed
    from a plate whose force it fixes, and where it slides the mu(I) force at its slip.

    Its friction is ``mu_s P`` at every interface, or, ``warm``, the size of the force in
    ``q`` (the last step's) where that is larger. At ``mu_s`` its slips are at least the
    mu(I) step's (mu(I) >= mu_s), so the start is on the sliding side of every kink it
    slides across; for a steep slip law (large ``i_0``), where mu(I) is close to mu_s, it
    is close to the solution. Warm, each interface resists with about the force it had:
    where plugs stick and break from one step to the next, that step's pattern of stuck
    and sliding interfaces is nearer the solution's than the last step's forces are
    (docs/model.md, "Rate-dependent friction", measures it)."""
    m, law, h = system
    cs, c2, us = law
    rough_a, rough_b = plates
    lam, tv = prox
    n = y.shape[0]
    # the plates' forces where the step slides there (those of the prox, its weights over h)
    fa = _resisting(q[0], cs[0], c2[0], warm)
    fb = _resisting(q[n], cs[n], c2[n], warm)
    for j in range(n + 1):
        lam[j] = h * _resisting(q[j], cs[j], c2[j], warm)
    if not rough_a:
        lam[0] = 0.0
    if not rough_b:
        lam[n] = 0.0
    x, a, b, tm, tp = tv
    tv_prox(y, m, lam, v, x, a, b, tm, tp)
    # momentum of layer i: m_i (v_i - y_i) = h (q_(i+1) - q_i)
    if not rough_a or v[0] != 0.0:
        q[0] = 0.0 if not rough_a else (fa if v[0] > 0.0 else -fa)
        for i in range(n):
            q[i + 1] = q[i] + m[i] * (v[i] - y[i]) / h
    else:
        q[n] = 0.0 if (not rough_b or v[n - 1] == 0.0) else (fb if v[n - 1] < 0.0 else -fb)
        for i in range(n - 1, -1, -1):
            q[i] = q[i + 1] - m[i] * (v[i] - y[i]) / h
    for j in range(n + 1):
        s = v[0] if j == 0 else -v[n - 1] if j == n else v[j] - v[j - 1]
        if s != 0.0 and c2[j] > cs[j]:
            u = abs(s)
            x0 = cs[j] + (c2[j] - cs[j]) * u / (u + us[j])
            q[j] = x0 if s > 0.0 else -x0
        else:
            q[j] = min(max(q[j], -cs[j]), cs[j])


@jit
def _attempt(y, system, plates, q, v, scratch, prox, spent, warm):
    """:func:`mui_step` from the forces in ``q`` (``warm``: or from :func:`_prox_start` warm,
    see :func:`mui_step`), and if that does not solve, once more from :func:`_prox_start` at
    ``mu_s``. Adds the iterations spent to ``spent[0]``, and sets ``spent[1]`` to at least
    1 if the second start was needed. Whether it solved."""
    its = mui_step(y, system, plates, q, v, scratch, spent, prox, warm)
    if its >= 0:
        spent[0] += its
        return True
    spent[0] += -1 - its
    spent[1] = max(spent[1], 1)
    _prox_start(y, system, plates, q, v, prox, np.bool_(False))
    # (np.bool_: a bool, as the call above passes; a literal False is a type of its own
    # and would compile a second copy)
    its = mui_step(y, system, plates, q, v, scratch, spent, prox, np.bool_(False))
    spent[0] += its if its >= 0 else -1 - its
    return its >= 0


@jit
def mui_advance(v, gz, system, plates, q, y, scratch, prox, keep, spent):
    """One implicit step of size ``h`` in place: ``v`` the velocities (in: at the start, out:
    at the end), ``q`` the forces (in: the last step's, the start of the solve, or of the
    warm start where they leave much unsolved, see :func:`mui_step`; out: this step's;
    all 0: none, and the solve starts from :func:`_prox_start` at mu_s), ``gz`` the
    body force per unit mass. A step :func:`_attempt` does not solve is retried from its
    start in 2, 4, ... :data:`SPLIT_MAX` equal substeps, each an :func:`_attempt`. ``spent[0]`` receives the Newton iterations spent (all attempts),
    ``spent[1]`` 0 if the first solve did it, 1 if the second start did, 2 if it took
    substeps, ``spent[2]`` the interfaces iterated (see :func:`mui_step`). ``y``,
    ``keep_v`` (length N), ``keep_q`` (N+1), ``lam`` (N+1) and ``tv`` are work arrays.
    Whether it solved."""
    m, law, h = system
    keep_v, keep_q = keep
    n = v.shape[0]
    spent[0] = 0
    spent[1] = 0
    spent[2] = 0
    for i in range(n):
        keep_v[i] = v[i]
        y[i] = v[i] + h * gz
    fresh = True
    for j in range(n + 1):
        keep_q[j] = q[j]
        fresh = fresh and q[j] == 0.0
    if fresh:
        # no previous forces (a member's first step): the constant-friction step's make a
        # start nearer the solution than the static bounds (a stack from rest on a slope:
        # half the work of its first step)
        _prox_start(y, system, plates, q, v, prox, np.bool_(False))
    if _attempt(y, system, plates, q, v, scratch, prox, spent, not fresh):
        return True
    spent[1] = 2
    k = 2
    while k <= SPLIT_MAX:
        for i in range(n):
            v[i] = keep_v[i]
        for j in range(n + 1):
            q[j] = keep_q[j]
        hk = h / k
        ok = True
        for _ in range(k):
            for i in range(n):
                y[i] = v[i] + hk * gz
            if not _attempt(y, (m, law, hk), plates, q, v, scratch, prox, spent,
                            np.bool_(False)):
                ok = False
                break
        if ok:
            return True
        k *= 2
    return False
