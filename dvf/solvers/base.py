"""The solver contract: what every solver in :data:`dvf.solvers.SOLVERS` provides.

A solver is a module (or subpackage) registered by one line in
:mod:`dvf.solvers`. The rest of dvf (scenes, the run path, the store, sweeps,
fits, the benchmarks) talks to it only through what is listed here, so adding
a solver touches its own folder and that line. A solver module must:

1. Define ``NAME``, the value of ``[run] solver`` that selects it.
2. Define ``OPTIONS``, an :class:`OptionSpec` of its own ``[run]`` keys with
   their defaults and checks. The scene validates ``[run]`` with it: an
   unknown key is refused (``run.KEY`` named), a missing one gets its default,
   and ``scene.solver_options`` holds the result, filled in.
3. Define ``WORK``, the name of the one work counter it fills (a key of
   :data:`WORK_COUNTERS`: ``n_events``, ``n_steps`` or ``n_rhs``).
4. Define ``solve(scene, v0, *, velocity=True, forces=False, events=False,
   diagnostics=False, progress=None, **options)`` that:

   a. checks ``v0`` with :func:`initial_batch` first (shape, NaN, inf);
   b. takes its options from :meth:`OptionSpec.merge`: the scene's ``[run]``
      values, each overridden by a keyword of the same name (an unknown keyword
      is a ``TypeError``), defaults filled in; and from nothing else;
   c. fills every observable of :data:`dvf.observables.SCHEMA` at every output
      time ``scene.times``, allocated with :func:`allocate`;
   d. keeps velocities, interface forces, the event log or diagnostics only
      where asked and where it can; what it cannot keep stays ``None`` / empty,
      and its docstring says which;
   e. calls ``progress(done_members, total_members, member_fraction, work_done)``,
      if given, at least once per member and about every :data:`SLICE_SECONDS`
      on long members: ``member_fraction`` (0..1) is its estimate of the share of
      the running member's *work* (steps, events or evaluations, which is what
      costs wall time) already done, not of its simulated time;
   f. returns a :class:`BatchResult`, or raises :class:`dvf.errors.RunError`
      when a member cannot finish (a budget ran out) and
      :class:`dvf.errors.InputError` when an option turns out unusable for this
      run (naming ``run.KEY``).
5. Be deterministic: the same scene, ``v0`` and options give bit-identical
   results, whatever the batch it is run in.

The generic tests (``tests/solvers/test_contract.py``) run every registered
solver on the exact results E1, E2 and E7 with a tolerance the solver
declares as ``TOLERANCE`` (relative velocity error on those scenes).
"""

from dataclasses import dataclass, field

import numpy as np

from .. import validators
from ..observables import COUNT_NAMES, N_FLOATS, by_name

#: work counters a solver may fill: name -> what one count is (for messages)
WORK_COUNTERS = {"n_events": "events", "n_steps": "steps",
                 "n_rhs": "right-hand-side evaluations"}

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
    :data:`dvf.observables.COUNT_NAMES` order, -1 until recorded; ``extw``: the
    float observables ``(members, time, 2)`` in :data:`dvf.observables.FLOAT_COLUMNS`
    order (the mean extremal plug width, the largest plug's share of the section);
    ``velocity``: ``(members, time, N)`` if kept, else a ``(members, 1, 1)`` placeholder
    for the kernels.
    """

    counts: np.ndarray
    extw: np.ndarray
    velocity: np.ndarray
    keep_velocity: bool

    def observables(self):
        """The schema's observables as ``name -> (members, time)`` arrays."""
        return by_name(self.counts, self.extw)


def allocate(members, times, layers, velocity, fill_velocity=True):
    """The output arrays every solver fills (see :class:`Outputs`).

    With ``fill_velocity=False`` the kept velocities are left unset, for a kernel that
    writes every value itself, NaN where it records nothing (it saves a pass over the
    largest output: 1 ns a value on the work-precision parabola)."""
    nt = np.asarray(times).size
    shape = (members, nt, layers) if velocity else (members, 1, 1)
    return Outputs(counts=np.full((members, nt, len(COUNT_NAMES)), -1, np.int64),
                   extw=np.full((members, nt, N_FLOATS), np.nan),
                   velocity=np.full(shape, np.nan) if fill_velocity else np.empty(shape),
                   keep_velocity=bool(velocity))


@dataclass
class BatchResult:
    """What a solver returns for a batch of ``members`` runs of one scene.

    ``observables``: name -> ``(members, time)`` array, one per entry of
    :data:`dvf.observables.SCHEMA` with its dtype; ``velocity`` ``(members, time,
    layer)`` and ``interface_force`` ``(members, time, interface)``, or None;
    per member ``convergence_time`` (NaN: not one cluster by ``t_end``),
    ``wall_time`` (s), ``ambiguous_onsets`` (onset resolutions with more than one
    overloaded interface; 0 for solvers without an onset rule) and ``status``
    (:data:`STATUS_OK`); ``work``: the solver's work counter (``WORK``) -> per
    member counts. ``events`` maps ``time``, ``kind``, ``interface``, ``member``
    to 1-D arrays and ``diagnostics`` ``time``, ``momentum``,
    ``external_force``, ``worst_static_ratio``, ``member`` (empty unless asked
    for and kept).
    """

    solver: str
    times: np.ndarray
    initial_velocity: np.ndarray
    observables: dict
    convergence_time: np.ndarray
    work: dict
    wall_time: np.ndarray
    velocity: object = None
    interface_force: object = None
    ambiguous_onsets: np.ndarray = None
    status: np.ndarray = None
    split_checks: bool = False
    events: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    event_kind_names: tuple = ()
    #: rate-dependent friction: Newton iterations of the implicit steps per member, in
    #: all and at most in one step, and the steps that needed a second start or
    #: substeps (None for other scenes)
    solve_iterations: np.ndarray = None
    solve_iterations_max: np.ndarray = None
    solve_retries: np.ndarray = None
    #: rate-dependent friction: the largest inertial number of any interface at any step
    #: end, per member (None for other scenes)
    max_inertial_number: np.ndarray = None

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


def result(solver, times, v0, out, convergence_time, work, wall_time, **extra):
    """A :class:`BatchResult` from the :class:`Outputs` a kernel filled."""
    return BatchResult(solver=solver, times=times, initial_velocity=v0,
                       observables=out.observables(), convergence_time=convergence_time,
                       work=work, wall_time=wall_time,
                       velocity=out.velocity if out.keep_velocity else None, **extra)

