"""Exact event-driven solver (``docs/model.md``, exact dynamics): the numba kernel's front end.

Between events every cluster has a constant acceleration, so the solution is
piecewise linear in time and every event time is closed-form. The kernel
(:mod:`dvf.solvers.event._kernel`) runs a whole batch of members in one call,
with no Python-level work per event.

Scenes that provably cannot split (``docs/model.md``, "Merge-only scenes"; "Leave out what a
scene does not need") skip the O(cluster size) split checks: only merges and
plate stick/release happen, and each event costs O(1) amortized with the
radix heap of event times keyed by cluster boundary (:mod:`._heap`; each
entry moves between buckets at most 64 times). Other scenes get the full
checks with the onset rule.
"""

import time

import numpy as np

from ... import validators
from ...errors import RunError
from ...jit import load
from .. import base
from . import _forces as forces
from . import _kernel as kernel
from . import _layout as layout
from . import _run as runner


def can_split(scene):
    """False when no cluster of ``scene`` can ever split or cross (merge-only scene).

    Internal forces of a cluster are convex combinations of its boundary
    forces (body forces are proportional to mass); a boundary force is at most
    ``max_j mu_d P`` when sliding, or a rough plate's ``mu_s P`` when held.
    If both are within ``min mu_s P`` over the internal interfaces, nothing
    inside a cluster can exceed its static bound, and where a plate hold fails
    the ratio rule lets the plate go first (its ratio is the largest). Only with
    ``onset = "ratio"`` and a positive internal strength.
    """
    cd = scene.dynamic_capacity
    cs = scene.static_capacity
    n = scene.layers
    if n == 1:
        return False
    weakest = cs[1:n].min()
    if scene.onset != "ratio" or weakest <= 0.0:
        # the bound argument says nothing splits once a failing plate hold has let go,
        # but which goes first is the onset rule's choice: the shallowest rule (and ties
        # at zero strength) can pick an internal interface before the plate
        return True
    rough = [j for j, plate in ((0, scene.plate_a), (n, scene.plate_b)) if plate == "rough"]
    strongest_boundary = max([cd.max()] + [cs[j] for j in rough])
    return not strongest_boundary <= weakest * (1.0 + forces.STICK_TOL)


def capacity(c):
    """A capacity per interface (``mu_d P`` or ``mu_s P``) as the kernel takes it: ``c``,
    or its one value (an array of one) where every interface has the same, which the
    kernel reads with :func:`._forces.cap` (8 bytes a layer less for each)."""
    return c[:1].copy() if bool((c == c[0]).all()) else c


def _work(n):
    F = np.zeros((layout.N_F, n + 1))
    I = np.full((layout.i_rows(n), n + 1), -1, np.int32)
    ctr = np.zeros(layout.ctr_size(n), np.int64)
    ctr[layout.C_HKIND] = layout.uses_blocks(n)
    return F, I, ctr


def state_bytes_per_layer(n):
    """Bytes of solver state per layer for ``n`` layers (beyond inputs and requested
    outputs): the state arrays, the plug bitmap and the event queue's blocks."""
    return (layout.N_F * 8 * (n + 1) + layout.i_rows(n) * 4 * (n + 1) + 8 * layout.ctr_size(n)) / n


def _grow(arr):
    out = np.zeros((2 * arr.shape[0],) + arr.shape[1:], arr.dtype)
    out[: arr.shape[0]] = arr
    return out


#: the cost of a member's set-up (clusters, forces and the queue of N layers) in events
#: per layer, the front end's work before the first report included: the progress bar
#: counts it as work, so that its ETA holds from the start (``scripts/progress_eta.py``
#: measures the ETA)
SETUP_EVENTS_PER_LAYER = 0.2


class _MemberClock:
    """Each member's wall time, from the kernel calls that ran it: a call that finishes
    several members (small ones) or runs part of one (a large one) shares its time
    among them by their events in it, a member's set-up counting as ``setup`` events."""

    def __init__(self, members, setup):
        self.wall = np.zeros(members)
        self.counted = np.zeros(members)  # events already given their time
        self.seen = np.zeros(members, bool)  # set-up already given its time
        self.setup = setup

    def call(self, before, after, used, seconds, events):
        """A kernel call that began at member ``before`` and left member ``after`` running
        (or all done), taking ``used`` events and ``seconds``; ``events``: the per-member
        event counts the kernel writes as members finish."""
        members = self.wall.size
        rows = np.arange(before, min(after + 1, members))
        if rows.size == 0:
            return
        share = np.zeros(rows.size)
        finished = rows < after
        share[finished] = events[rows[finished]] - self.counted[rows[finished]]
        if not finished[-1]:  # the member still running: the call's other events
            share[-1] = max(used - share[finished].sum(), 0.0)
        self.counted[rows] += share
        share += np.where(self.seen[rows], 0.0, self.setup)
        self.seen[rows] = True
        total = share.sum()
        self.wall[rows] += seconds * (share / total if total > 0 else 1.0 / rows.size)


def splits_inside(scene):
    """Whether a cluster of ``scene`` may split at an internal interface, where
    :func:`can_split` says it may split or cross somewhere. False for a pipe of uniform
    shells (one density, one ``mu_s`` at every interface with friction, a positive
    pressure, the ratio rule): docs/model.md ("A pipe of uniform shells cannot split
    either") bounds its internal forces strictly below their static bounds, and a
    failing wall hold goes first; its runs then skip the internal scans
    (:data:`._kernel.FULL_UNSCANNED`), which would find nothing."""
    if scene.geometry != "pipe" or scene.onset != "ratio":
        return True
    rho = scene.interface_density  # the layers' densities, averaged pairwise: exact
    mu_s = scene.mu_s[1:] if scene.plate_b == "rough" else scene.mu_s[1:-1]
    # (at P = 0 every bound is 0 and the strict margin of the derivation with it)
    uniform = (np.all(rho == rho[0]) and mu_s.size > 0 and np.all(mu_s == mu_s[0])
               and mu_s[0] > 0.0 and bool(np.all(scene.pressure > 0.0)))
    return not uniform


def _member_share(events_done, finished, n, split_checks, time_share):
    """Estimated share of the running member's work done (see :func:`solve`,
    ``progress``): ``finished`` are the event counts of the members already done.
    The set-up, done by the first report, counts as :data:`SETUP_EVENTS_PER_LAYER` x N.

    On a merge-only scene the events a member needs are at most N - 1, and the share is
    events over that. Where clusters can split, the expectation (the mean of the members
    finished, N - 1 until one is) is a guess a member may exceed many times over: past
    half of it the share follows ``1 - E / (4 x)`` (``x`` the work done, ``E`` the work
    expected; the same value and slope at ``x = E / 2``), so the bar keeps moving, ever
    slower, instead of resting at its cap while the member's late events run."""
    in_member = events_done - float(finished.sum())
    expected = float(finished.mean()) if split_checks and finished.size else max(n - 1, 1)
    setup = SETUP_EVENTS_PER_LAYER * n
    done, whole = in_member + setup, max(expected, 1.0) + setup
    share = done / whole
    if split_checks and done > whole / 2:
        share = 1.0 - whole / (4.0 * done)
    return min(max(share, min(max(time_share, 0.0), 1.0)), 0.99)


def _solve(job):
    """The exact solver's part of :meth:`dvf.solvers.base.Solver.solve`.

    Keyword ``split_checks`` (bool or None): force the full split checks on (True) or
    off (False; only valid for merge-only scenes); None chooses from :func:`can_split`
    and :func:`splits_inside` (the full path, without its internal scans where no
    cluster can split inside: the same results). Diagnostics are per-event-time
    momentum, external force and worst static ratio (they cost O(N) per event). The
    share of a member's work that ``progress`` gets is estimated as events over the
    events a member needs: at most N - 1 where no cluster splits (each merge removes
    one of N clusters), elsewhere the mean of the members already finished (N - 1 until
    one is; see :func:`_member_share`); never less than the share of simulated time.
    Until a member has finished, the share of a run whose clusters can split is a
    guess, reported as such (``known=False``: a bar shows no remaining time).
    """
    scene, v0, progress, out = job.scene, job.v0, job.progress, job.out
    velocity, forces_kept = job.keep.velocity, job.keep.forces
    events, diagnostics = job.keep.events, job.keep.diagnostics
    split_checks = job.keywords["split_checks"]
    members, n = v0.shape
    if split_checks is None:
        path = kernel.MERGE_ONLY if not can_split(scene) else (
            kernel.FULL if splits_inside(scene) else kernel.FULL_UNSCANNED)
    elif not split_checks and can_split(scene):
        raise ValueError("split_checks=False is only valid for scenes that cannot split "
                         "(see can_split)")
    else:
        path = kernel.FULL if split_checks else kernel.MERGE_ONLY
    splits = path == kernel.FULL  # a member may take more events than N - 1
    times = np.asarray(scene.times, dtype=float)
    nt = times.size
    m = np.ascontiguousarray(scene.mass, dtype=float)
    cd = capacity(scene.dynamic_capacity)  # made before the state, so its temporaries
    cs = capacity(scene.static_capacity)  # are not in the peak
    opt = np.zeros(kernel.N_OPT, np.int64)
    opt[kernel.O_ROUGH_A] = scene.plate_a == "rough"
    opt[kernel.O_ROUGH_B] = scene.plate_b == "rough"
    opt[kernel.O_SPLITS] = path
    opt[kernel.O_RULE] = forces.RULE_RATIO if scene.onset == "ratio" else forces.RULE_SHALLOWEST
    opt[kernel.O_VEL] = bool(velocity)
    opt[kernel.O_EVENTS] = bool(events)
    opt[kernel.O_FORCES] = bool(forces_kept)
    opt[kernel.O_DIAG] = bool(diagnostics)
    max_events = max_events_of(job.options, n)
    opt[kernel.O_MAX_EVENTS] = max_events
    opt[kernel.O_PIPE] = scene.geometry == "pipe"

    force_out = np.full((members, nt, n + 1) if forces_kept else (members, 1, 1), np.nan)
    scalars = np.zeros((members, runner.N_SCALARS))
    status = np.zeros(members, np.int64)
    F, I, ctr = _work(n)
    cap = 4 * (n + 4) if events else 1
    log_t, log_i = np.zeros(cap), np.zeros((cap, 3), np.int32)
    cap = n + 16 if diagnostics else 1
    dg, dg_m = np.zeros((cap, 4)), np.zeros(cap, np.int32)

    model = (m, float(scene.gz), cd, cs)
    run = (opt, times, float(scene.t_end))
    first_row = 0
    budget = 1 << 12  # events per kernel call; adapted to about base.SLICE_SECONDS
    events_done = 0
    ctr[layout.C_ROW] = 0
    ctr[layout.C_PHASE] = 0
    outputs = (out.velocity, force_out, out.counts, out.floats, scalars, status)
    load(runner.run_batch, v0, model, run, (F, I, ctr), (log_t, log_i, dg, dg_m), outputs)
    clock = _MemberClock(members, SETUP_EVENTS_PER_LAYER * n)
    while True:
        ctr[layout.C_BUDGET] = budget
        t0 = time.perf_counter()
        runner.run_batch(v0, model, run, (F, I, ctr), (log_t, log_i, dg, dg_m), outputs)
        spent = time.perf_counter() - t0
        result = ctr[layout.C_RESULT]
        if result == runner.NEED_LOG:
            log_t, log_i = _grow(log_t), _grow(log_i)
        elif result == runner.NEED_DIAG:
            dg, dg_m = _grow(dg), _grow(dg_m)
        used = budget - int(ctr[layout.C_BUDGET])  # events, and split checks' scans
        if used >= budget:
            budget = int(min(max(1 << 10, budget * base.SLICE_SECONDS / max(spent, 1e-6)),
                             1 << 26))
        row = int(ctr[layout.C_ROW])
        running = int(ctr[layout.C_EVENTS]) if row < members and ctr[layout.C_PHASE] == 1 else 0
        before = events_done
        events_done = int(scalars[:row, runner.SCALAR_EVENTS].sum()) + running
        clock.call(first_row, row, events_done - before, spent,
                   scalars[:, runner.SCALAR_EVENTS])
        first_row = row
        sim_t = float(np.array(ctr[layout.C_LAST]).view(np.float64)) if ctr[layout.C_PHASE] == 1 else 0.0
        share = 0.0 if row >= members else _member_share(
            events_done, scalars[:row, runner.SCALAR_EVENTS], n, splits,
            sim_t / (float(scene.t_end) or 1.0))
        # where clusters split, a member's events are not known until one has finished
        progress(row, members, share, events_done, known=not splits or row > 0)
        if result == runner.DONE:
            break

    bad = np.nonzero(status != runner.STATUS_OK)[0]
    if bad.size:
        i = int(bad[0])
        raise RunError(f"member {i}: more than run.max_events = {max_events} events "
                       f"before t_end = {scene.t_end}; raise run.max_events if this scene "
                       "really needs that many")
    nlog = int(ctr[layout.C_LOGN])
    ndg = int(ctr[layout.C_DIAGN])
    ev = {}
    if events:
        ev = {"time": log_t[:nlog].copy(), "kind": log_i[:nlog, 0].astype(np.int8),
              "interface": log_i[:nlog, 1].copy(), "member": log_i[:nlog, 2].copy()}
    dg_out = {}
    if diagnostics:
        dg_out = {"time": dg[:ndg, 0].copy(), "momentum": dg[:ndg, 1].copy(),
                  "external_force": dg[:ndg, 2].copy(),
                  "worst_static_ratio": dg[:ndg, 3].copy(), "member": dg_m[:ndg].copy()}
    return base.Solved(convergence_time=scalars[:, runner.SCALAR_CONVERGENCE],
                       work=scalars[:, runner.SCALAR_EVENTS].astype(np.int64),
                       wall_time=clock.wall,
                       interface_force=force_out,
                       ambiguous_onsets=scalars[:, runner.SCALAR_AMBIGUOUS].astype(np.int64),
                       status=status, events=ev, diagnostics=dg_out,
                       settings={"split_checks": int(path)})


def max_events_of(options, layers):
    """The events a member may take: ``[run] max_events``, by default 1000 (N + 1) +
    100 000 (far beyond what a scene of N layers needs: a runaway guard)."""
    given = options["max_events"]
    return 1000 * (layers + 1) + 100_000 if given is None else int(given)


OPTIONS = base.OptionSpec(base.Option(
    "max_events", lambda value, key: validators.integer(value, key, minimum=1), None,
    "events a member may take before the run fails (default 1000 (N + 1) + 100000)"))

SOLVER = base.Solver(
    kernels=(runner.run_batch,),
    name="event", work="n_events", solving=_solve, options=OPTIONS,
    description="the exact event-driven solver",
    tolerance=1e-12,  # relative velocity error on the exact scenes of the contract tests
    keeps=("forces", "events", "diagnostics"), keywords={"split_checks": None},
    event_kinds=kernel.EVENT_KINDS, prefill_velocity=False)  # run_batch writes every value
solve = SOLVER.solve
