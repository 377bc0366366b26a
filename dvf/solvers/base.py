"""The solver contract and its template: what every solver of :data:`dvf.solvers.SOLVERS` is.

A solver is a module (or subpackage) named in :data:`dvf.solvers.REGISTRY` by its
module path; it is imported the first time a scene or a run asks for it. The rest
of dvf (scenes, the run path, the store, sweeps, fits, reports, the benchmarks)
talks to it only through what is listed here, so adding a solver touches its own
folder and that one line. A solver module defines ``SOLVER``, a :class:`Solver`
that declares:

1. ``name``, the value of ``[run] solver`` that selects it, and ``description``,
   one line in words (the report and ``dvf run --help`` print it);
2. ``options``, an :class:`OptionSpec` of its own ``[run]`` keys with their
   defaults and checks. The scene validates ``[run]`` with it: an unknown key is
   refused (``run.KEY`` named), a missing one gets its default, and
   ``scene.solver_options`` holds the result, filled in;
3. ``work``, the name of the one work counter it fills (a key of
   :data:`WORK_COUNTERS`: ``n_events``, ``n_steps`` or ``n_rhs``);
4. its capabilities: ``laws`` (the ``[friction] law`` values it runs),
   ``geometries`` (``channel``, ``pipe``), ``keeps`` (which of ``forces``,
   ``events``, ``diagnostics`` it can keep besides the velocities), ``keywords``
   (Python-only keywords of ``solve`` with their defaults) and ``extras`` (its
   per-member results beyond the contract, name -> ``(long_name, units,
   comment)``, stored beside the contract's scalars);
5. ``tolerance``: the relative velocity error it reaches on the exact results
   E1, E2 and E7 at its default options (the generic tests hold it to that);
6. ``solving(job)``, the solver's own function: the only code a solver writes.

:meth:`Solver.solve` runs the contract's steps around ``solving``, so that no solver
repeats them: it checks ``v0`` (:func:`initial_batch`: shape, NaN, inf), merges the
options (:meth:`OptionSpec.merge`: the scene's ``[run]`` values, each overridden by
a keyword of the same name, defaults filled in; an unknown keyword is a
``TypeError``), allocates the observables of :data:`dvf.observables.SCHEMA` at
every output time (:class:`Outputs`; ``allocates=False`` for a solver that
computes them from velocities), hands the solver a :class:`Job`, and makes the
:class:`BatchResult` from the :class:`Solved` it returns. ``solving``:

a. fills the observables at every output time ``scene.times`` (``job.out``), or
   returns them;
b. keeps velocities, interface forces, the event log or diagnostics only where
   ``job`` asks (what it cannot keep, by ``keeps``, is never asked);
c. calls ``job.progress(done_members, total_members, member_fraction, work_done)``
   about every :data:`SLICE_SECONDS` on long members: ``member_fraction`` (0..1) is
   its estimate of the share of the running member's *work* (steps, events or
   evaluations, which is what costs wall time) already done, not of its simulated
   time. The template makes it at most 0.99 and never lower than the last report
   of the same member, and reports the batch's end (the solver reports each member's).
   A solver whose share is a guess that the work may outrun (an exact run whose
   clusters can split, before any member has finished) adds ``known=False``; the
   template passes it on to a callable that takes a keyword ``known`` (so that a bar
   shows no remaining time for it) and leaves it out for one that does not;
d. raises :class:`dvf.errors.RunError` when a member cannot finish (a budget ran
   out) and :class:`dvf.errors.InputError` when an option turns out unusable for
   this run (naming ``run.KEY``);
e. is deterministic: the same scene, ``v0`` and options give bit-identical
   results, whatever the batch it is run in.

The generic tests (``tests/solvers/test_contract.py``) run every registered
solver on E1, E2 and E7 and check its declarations.
"""

from dataclasses import dataclass, field

import numpy as np

from .. import validators
from . import WORK_COUNTERS
from ..observables import COUNT_NAMES, N_FLOATS, by_name


STATUS_OK = 0  # per-member status of a finished member

#: wall time of one kernel call of the solvers that run in slices (s): Ctrl-C and
#: progress reports happen between calls
SLICE_SECONDS = 0.2


@dataclass(frozen=True)
class Option:
    """One ``[run]`` option of a solver.

    ``check(value, key)`` validates a given value (raising
    :class:`~dvf.errors.InputError` naming ``key``) and returns it as used;
    ``default`` is a value, or a function ``default(options_so_far, t_end)`` of
    the options before it and the run's ``t_end``.
    """

    name: str
    check: object
    default: object
    help: str = ""


class OptionSpec:
    """The ``[run]`` options of one solver, read in the order given.

    ``finish(options, t_end)`` may check the options together (raising
    :class:`~dvf.errors.InputError`).
    """

    def __init__(self, *options, finish=None):
        self.options = tuple(options)
        self.finish = finish

    @property
    def names(self):
        return tuple(o.name for o in self.options)

    def read(self, run, t_end, prefix="run", finish=True):
        """The options of a ``[run]`` table, checked, defaults filled in (and checked
        together by ``finish`` unless ``finish`` is False)."""
        out = {}
        for opt in self.options:
            key = f"{prefix}.{opt.name}"
            if opt.name in run:
                out[opt.name] = opt.check(run[opt.name], key)
            else:
                out[opt.name] = opt.default(out, t_end) if callable(opt.default) else opt.default
        if finish and self.finish is not None:
            self.finish(out, t_end)
        return out

    def merge(self, scene, overrides):
        """The options of a run: the scene's ``[run]`` keys of this solver (if it is the
        scene's solver), each replaced by a keyword of ``solve`` of the same name
        (None: not given), read like a ``[run]`` table, so that defaults which follow
        another option (``plug_tol`` follows ``eps``) follow the value used. The
        joint check of a scene (``finish``) is not applied: from Python a run may ask
        for what a scene file may not (one step over the whole run, say)."""
        unknown = sorted(set(overrides) - set(self.names))
        if unknown:
            raise TypeError(f"unknown option {unknown[0]!r}; valid: "
                            f"{', '.join(self.names) or 'none'}")
        run = scene.source.get("run", {})
        given = {name: run[name] for name in self.names if name in run}
        given.update({k: v for k, v in overrides.items() if v is not None})
        return self.read(given, scene.t_end, finish=False)


def positive(value, key):
    return validators.real(value, key, positive=True)


def choice(options):
    return lambda value, key: validators.choice(value, key, options)


def initial_batch(scene, v0):
    """``v0`` as a C-contiguous (members x N) float array, checked against the scene and
    for NaN / inf (every solver's first step)."""
    v0 = np.atleast_2d(np.ascontiguousarray(v0, dtype=float))
    if v0.shape[1] != scene.layers:
        raise ValueError(f"v0 has {v0.shape[1]} layers, the scene {scene.layers}")
    if not np.all(np.isfinite(v0)):
        raise ValueError("v0 contains NaN or inf")
    return v0


@dataclass
class Outputs:
    """Output arrays of a batch, allocated by :func:`allocate` (what kernels fill).

    ``counts``: the integer observables of the schema, ``(members, time, k)`` in
    :data:`dvf.observables.COUNT_NAMES` order, -1 until recorded; ``floats``: the
    float observables ``(members, time, 2)`` in :data:`dvf.observables.FLOAT_COLUMNS`
    order (the mean extremal plug width, the largest plug's share of the section);
    ``velocity``: ``(members, time, N)`` if kept, else a ``(members, 1, 1)`` placeholder
    for the kernels.
    """

    counts: np.ndarray
    floats: np.ndarray
    velocity: np.ndarray
    keep_velocity: bool

    def observables(self):
        """The schema's observables as ``name -> (members, time)`` arrays."""
        return by_name(self.counts, self.floats)


def allocate(members, times, layers, velocity, fill_velocity=True):
    """The output arrays every solver fills (see :class:`Outputs`).

    With ``fill_velocity=False`` the kept velocities are left unset, for a kernel that
    writes every value itself, NaN where it records nothing (it saves a pass over the
    largest output: 1 ns a value on the work-precision parabola)."""
    nt = np.asarray(times).size
    shape = (members, nt, layers) if velocity else (members, 1, 1)
    return Outputs(counts=np.full((members, nt, len(COUNT_NAMES)), -1, np.int64),
                   floats=np.full((members, nt, N_FLOATS), np.nan),
                   velocity=np.full(shape, np.nan) if fill_velocity else np.empty(shape),
                   keep_velocity=bool(velocity))


@dataclass(kw_only=True)
class Kept:
    """What a run keeps beside the observables, as :class:`BatchResult` and
    :class:`Solved` both carry it (see :class:`BatchResult`)."""

    velocity: object = None
    interface_force: object = None
    packing: object = None
    ambiguous_onsets: np.ndarray = None
    status: np.ndarray = None
    events: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)


@dataclass
class BatchResult(Kept):
    """What a solver returns for a batch of ``members`` runs of one scene.

    ``observables``: name -> ``(members, time)`` array, one per entry of
    :data:`dvf.observables.SCHEMA` with its dtype; ``velocity`` ``(members, time,
    layer)``, ``interface_force`` ``(members, time, interface)`` and ``packing`` (the
    solid fraction per interface of a scene with ``[packing]``, kept with the velocities)
    ``(members, time, interface)``, or None;
    per member ``convergence_time`` (NaN: not one cluster by ``t_end``),
    ``wall_time`` (s), ``ambiguous_onsets`` (onset resolutions with more than one
    overloaded interface; 0 for solvers without an onset rule) and ``status``
    (:data:`STATUS_OK`); ``work``: the solver's work counter (its ``work``) -> per
    member counts. ``events`` maps ``time``, ``kind`` (an index into
    ``event_kinds``), ``interface``, ``member`` to 1-D arrays and ``diagnostics``
    ``time``, ``momentum``, ``external_force``, ``worst_static_ratio``, ``member``
    (empty unless asked for and kept). ``extras``: the solver's own per-member
    results (its :attr:`Solver.extras`, name -> ``(members,)`` array, only those it
    made for this run); ``settings``: what it chose for the whole batch (name ->
    int, float or str; the exact solver's ``split_checks``).
    """

    solver: str
    times: np.ndarray
    initial_velocity: np.ndarray
    observables: dict
    convergence_time: np.ndarray
    work: dict
    wall_time: np.ndarray
    event_kinds: tuple = ()

    def __post_init__(self):
        members = self.initial_velocity.shape[0]
        if self.ambiguous_onsets is None:
            self.ambiguous_onsets = np.zeros(members, np.int64)
        if self.status is None:
            self.status = np.full(members, STATUS_OK, np.int64)
        if len(self.work) != 1 or next(iter(self.work)) not in WORK_COUNTERS:
            raise ValueError(f"work must name one counter of {', '.join(WORK_COUNTERS)}")

    @property
    def work_count(self):
        """Per-member counts of the solver's one work counter (events, steps, ...)."""
        return next(iter(self.work.values()))

    @property
    def work_unit(self):
        """What one count of :attr:`work_count` is, in words (``"events"``, ...)."""
        return WORK_COUNTERS[next(iter(self.work))]


@dataclass(frozen=True)
class Keep:
    """What a run keeps besides the observables (only what its solver can keep)."""

    velocity: bool = True
    forces: bool = False
    events: bool = False
    diagnostics: bool = False


@dataclass
class Job:
    """What :meth:`Solver.solve` hands a solver's ``solving`` function.

    ``scene``; ``v0`` (members x N, checked); ``options`` (its ``[run]`` options,
    merged and filled in); ``keywords`` (its Python-only keywords, defaults filled
    in); ``keep`` (:class:`Keep`); ``out`` (the :class:`Outputs` to fill, or None for
    a solver that does not allocate); ``progress`` (a callable, never None; see the
    contract, item c).
    """

    scene: object
    v0: np.ndarray
    options: dict
    keywords: dict
    keep: Keep
    out: object
    progress: object

    @property
    def members(self):
        return self.v0.shape[0]

    @property
    def times(self):
        return np.asarray(self.scene.times, dtype=float)


@dataclass
class Solved(Kept):
    """What a solver's ``solving`` function returns: the per-member results the
    template cannot know. ``observables`` and ``velocity`` default to those of
    ``job.out``; the rest are the fields of :class:`BatchResult` of the same name."""

    convergence_time: np.ndarray
    work: np.ndarray
    wall_time: np.ndarray
    observables: dict = None


class _Reports:
    """The progress callable a solver gets: at most 0.99 of a member, never below its
    last report of the same member, and nothing when nobody listens."""

    def __init__(self, progress):
        self.progress = progress
        self.member, self.share = -1, 0.0
        self.tells_known = progress is not None and _takes_keyword(progress, "known")

    @property
    def listening(self):
        """Whether anybody takes the reports (a solver may skip the work of making them)."""
        return self.progress is not None

    def __call__(self, done, total, share, work, known=True):
        if self.progress is None:
            return
        share = min(max(float(share), 0.0), 0.99)
        if done == self.member:
            share = max(share, self.share)
        self.member, self.share = done, share
        if self.tells_known:
            self.progress(done, total, share, work, known=bool(known))
        else:
            self.progress(done, total, share, work)


def _takes_keyword(fun, name):
    """Whether ``fun`` can be called with the keyword ``name``."""
    import inspect

    try:
        params = inspect.signature(fun).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature
        return False
    return any(p.name == name and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
               or p.kind == p.VAR_KEYWORD for p in params)


#: what a solver may keep besides the velocities (its ``keeps``)
KEEPABLE = ("forces", "events", "diagnostics")


@dataclass(frozen=True)
class Solver:
    """A solver's declarations and the template that runs its ``solving`` function
    (the contract at the top of this module)."""

    name: str
    description: str
    work: str
    tolerance: float
    solving: object
    options: OptionSpec = field(default_factory=OptionSpec)
    laws: tuple = ("constant",)
    geometries: tuple = ("channel", "pipe")
    #: whether it runs friction that follows the packing (a scene's ``[packing]``)
    packing: bool = False
    keeps: tuple = ()
    keywords: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    event_kinds: tuple = ()
    #: whether the template allocates the :class:`Outputs` (False: the solver computes
    #: the observables from velocities it returns), and whether their velocities are
    #: set to NaN first (False for a kernel that writes every value itself)
    allocates: bool = True
    prefill_velocity: bool = True
    #: the numba functions its runs call first (whose cache says whether a run compiles)
    kernels: tuple = ()

    def __post_init__(self):
        if self.work not in WORK_COUNTERS:
            raise ValueError(f"{self.name}: work must be one of {', '.join(WORK_COUNTERS)}")
        if set(self.keeps) - set(KEEPABLE):
            raise ValueError(f"{self.name}: keeps must be among {', '.join(KEEPABLE)}")
        if "\n" in self.description or not self.description:
            raise ValueError(f"{self.name}: the description is one line")

    def kernels_ready(self):
        """Whether its kernels are compiled or cached (False: the next run compiles them)."""
        from ..jit import cached

        return all(cached(k) for k in self.kernels)

    def solve(self, scene, v0, *, velocity=True, forces=False, events=False, diagnostics=False,
              progress=None, **options):
        """Run this solver on the initial profiles ``v0`` (members x N, or N) of ``scene``.

        ``velocity``, ``forces``, ``events``, ``diagnostics``: what to keep besides the
        observables (what the solver cannot keep, by :attr:`keeps`, stays None /
        empty); ``progress``: see the contract (item c); ``options``: its ``[run]``
        options and its Python-only :attr:`keywords`. Returns a :class:`BatchResult`.
        """
        v0 = initial_batch(scene, v0)
        keywords = dict(self.keywords)
        for name in set(options) & set(keywords):
            keywords[name] = options.pop(name)
        merged = self.options.merge(scene, options)
        keep = Keep(velocity=bool(velocity), forces=bool(forces) and "forces" in self.keeps,
                    events=bool(events) and "events" in self.keeps,
                    diagnostics=bool(diagnostics) and "diagnostics" in self.keeps)
        times = np.asarray(scene.times, dtype=float)
        out = (allocate(v0.shape[0], times, scene.layers, keep.velocity,
                        fill_velocity=self.prefill_velocity)
               if self.allocates else None)
        reports = _Reports(progress)
        done = self.solving(Job(scene, v0, merged, keywords, keep, out, reports))
        members = v0.shape[0]
        reports(members, members, 0.0, int(np.sum(done.work)))
        observables = done.observables if done.observables is not None else out.observables()
        kept_velocity = done.velocity if done.velocity is not None else (
            out.velocity if out is not None else None)
        return BatchResult(
            solver=self.name, times=times, initial_velocity=v0, observables=observables,
            convergence_time=done.convergence_time, work={self.work: done.work},
            wall_time=done.wall_time, velocity=kept_velocity if keep.velocity else None,
            interface_force=done.interface_force if keep.forces else None,
            packing=done.packing if keep.velocity else None,
            ambiguous_onsets=done.ambiguous_onsets, status=done.status,
            events=done.events if keep.events else {},
            diagnostics=done.diagnostics if keep.diagnostics else {},
            event_kinds=self.event_kinds, extras=dict(done.extras), settings=dict(done.settings))
