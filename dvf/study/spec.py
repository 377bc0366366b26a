"""A sweep file read and checked: :class:`Sweep` and :func:`load_sweep`.

A sweep file (TOML) has ``[sweep]`` (``name``, ``members`` per grid point,
master ``seed``, optional ``members_per_task``), ``[base]`` (a scene table),
``[grid]`` (scene keys, dotted for nested ones such as ``"profile.kind"``,
each a non-empty list; the sweep is their Cartesian product) and optionally
``[output]`` (``observables``: which count observables to keep, default all;
``velocity = true`` to keep every member's velocity profile at every output
time as well). The output times come from ``base.run`` and are the same at
every grid point. Every key is checked before any work starts.
"""

import hashlib
import itertools
import json
from pathlib import Path

import numpy as np

from .. import overrides as override, profiles, store, validators
from ..api import check_output_memory
from ..errors import InputError
from ..observables import SCHEMA
from ..scene import Scene, parse_toml, read_toml, require_memory


SWEEP_KEYS = ("sweep", "base", "grid", "zip", "output")


SWEEP_TABLE_KEYS = ("name", "members", "seed", "members_per_task")


OUTPUT_KEYS = ("observables", "velocity")


OBSERVABLES = tuple(obs.name for obs in SCHEMA)

#: the run keys that make the output times, which every grid point shares (not swept)
TIME_KEYS = ("t_end", "times", "samples", "spacing", "t_first")
#: layer-runs (members x layers) of a task that :meth:`Sweep.task_members` aims at
LAYER_RUNS = 2_000_000
#: the most members per point and grid points a sweep may have (every run is a task's
#: share of the journal and of the output's arrays)
MAX_MEMBERS, MAX_POINTS = 10**9, 10**6



def _set_dotted(table, key, value):
    parts = key.split(".")
    for part in parts[:-1]:
        table = table.setdefault(part, {})
        if not isinstance(table, dict):
            raise InputError(f"grid.{key}", f"{part} is not a table in base")
    table[parts[-1]] = value


def _copy(d):
    return json.loads(json.dumps(d))


class Sweep:
    """A validated sweep: grid points as scenes, task plan, provenance."""

    def __init__(self, spec, text, validate=True, progress=None):
        self.text = text
        self.digest = hashlib.sha256(text.encode()).hexdigest()
        spec = override.split_sweep(spec)  # what the command line set, kept in the text
        for key in spec:
            if key not in SWEEP_KEYS:
                raise InputError(key, f"unknown table{validators.suggestion(key, SWEEP_KEYS)}; "
                                 f"expected one of {', '.join(SWEEP_KEYS)}")
        for key in ("sweep", "base"):
            if not isinstance(spec.get(key), dict):
                raise InputError(key, "required table")
        sw = spec["sweep"]
        for key in sw:
            if key not in SWEEP_TABLE_KEYS:
                raise InputError(f"sweep.{key}", "unknown key"
                                 + validators.suggestion(key, SWEEP_TABLE_KEYS))
        self.name = sw.get("name", "sweep")
        if not isinstance(self.name, str):
            raise InputError("sweep.name", f"must be a string, got {type(self.name).__name__}")
        self.members = _int(sw, "members", 1, maximum=MAX_MEMBERS)
        self.seed = validators.seed(sw.get("seed", 0), "sweep.seed")
        self.members_per_task_given = _int(sw, "members_per_task", 1, default=None)
        grid = spec.get("grid", {})
        if not isinstance(grid, dict):
            raise InputError("grid", "must be a table of lists")
        self.keys = list(grid)
        self.values = [_grid_list("grid", key, grid[key]) for key in self.keys]
        self.table_of = {key: "grid" for key in self.keys}  # where each swept key is set
        # [zip]: lists of one length, paired, swept together along the first key's axis
        zipped = spec.get("zip", {})
        if not isinstance(zipped, dict):
            raise InputError("zip", "must be a table of lists of one length")
        self.zip_keys, self.zip_values = [], []
        for key in zipped:
            if key in grid:
                raise InputError(f"zip.{key}", "is in [grid] too: a key is swept once")
            first = not self.zip_keys
            vals = _grid_list("zip", key, zipped[key], coordinate=first)
            if not first and len(vals) != len(self.zip_values[0]):
                raise InputError(f"zip.{key}", f"has {len(vals)} values, zip.{self.zip_keys[0]} "
                                 f"{len(self.zip_values[0])}: zipped lists pair their values "
                                 "one to one")
            self.zip_keys.append(key)
            self.zip_values.append(vals)
            self.table_of[key] = "zip"
        if self.zip_keys:  # the first zipped key is the axis; the others ride along it
            self.keys.append(self.zip_keys[0])
            self.values.append(self.zip_values[0])
        out = spec.get("output", {})
        for key in out:
            if key not in OUTPUT_KEYS:
                raise InputError(f"output.{key}", "unknown key"
                                 + validators.suggestion(key, OUTPUT_KEYS))
        observables = out.get("observables", list(OBSERVABLES))
        if not isinstance(observables, list) or not observables:
            raise InputError("output.observables", "must be a non-empty list of names, one of "
                             f"{', '.join(OBSERVABLES)}")
        self.observables = list(observables)
        for name in self.observables:
            if name not in OBSERVABLES:
                raise InputError("output.observables", f"unknown observable {name!r}; "
                                 f"one of {', '.join(OBSERVABLES)}")
        self.velocity = out.get("velocity", False)
        if not isinstance(self.velocity, bool):
            raise InputError("output.velocity", f"must be true or false, got {self.velocity!r}")
        self.base = spec["base"]
        self.dims = [store.dim_name(key) for key in self.keys]
        self.n_points = int(np.prod([len(v) for v in self.values], dtype=object))
        if self.n_points > MAX_POINTS:
            raise InputError("grid", f"{self.n_points:.3g} grid points (the product of the "
                             f"lists' lengths); at most {MAX_POINTS:.0e} in one sweep")
        self._cache = {}
        # every point is validated up front, keeping only what the plan needs (not the
        # scenes' arrays: 200 points of 10^6 layers would hold gigabytes); a worker
        # running one task builds its one scene
        self.layers, self._profile_keys, solvers = [], [], set()
        if validate:
            show = progress is not None and self.n_points > 2000
            for k, point in enumerate(self.points()):
                sc = self._scene(point)
                self.layers.append(sc.layers)
                solvers.add(sc.solver)
                self._profile_keys.append(set(sc.source.get("profile", {})))
                if show and (k % 500 == 499 or k == self.n_points - 1):
                    progress(k + 1, self.n_points)
        #: the solvers the points run (known where the sweep was validated)
        self.solvers = sorted(solvers)
        self.times = self.scene(0).times
        # the sweep process holds every member's observables and counts (Assembly)
        per_member = 8 * (len(self.observables) * len(self.times) + 8)
        require_memory(self.n_points * self.members * per_member, "sweep.members",
                       f"{self.n_points} point(s) x {self.members} member(s) x "
                       f"{len(self.times)} output times of {len(self.observables)} "
                       "observable(s) in the sweep process", ": fewer members, output "
                       "times or observables")

    def scene(self, p):
        """The scene of grid point ``p`` (flat index), built anew (the last few are kept)."""
        if p not in self._cache:
            if len(self._cache) >= 4:
                self._cache.pop(next(iter(self._cache)))
            self._cache[p] = self._scene(self.points()[p])
        return self._cache[p]

    def points(self):
        """Grid points as tuples of values, C order (last key fastest)."""
        return list(itertools.product(*self.values)) if self.keys else [()]

    @property
    def shape(self):
        return tuple(len(v) for v in self.values)

    def _scene(self, point):
        table = _copy(self.base)
        for key, value in zip(self.keys, point):
            _set_dotted(table, key, value)
        if self.zip_keys:  # the zipped partners of the point's value on the zip axis
            i = self.zip_values[0].index(point[-1])
            for key, vals in zip(self.zip_keys[1:], self.zip_values[1:]):
                _set_dotted(table, key, vals[i])
        # base profile keys that this point's profile kind does not use are dropped
        prof = table.get("profile")
        if isinstance(prof, dict) and prof.get("kind") in profiles.KINDS:
            spec = profiles.KINDS[prof["kind"]].keys
            allowed = {"kind"} | {name for name, _, _ in spec}
            swept = {k.split(".", 1)[1] for k in self.table_of if k.startswith("profile.")}
            for name in list(prof):
                if name not in allowed and name not in swept and name in self._base_profile():
                    del prof[name]
        try:
            return Scene.from_dict(table)
        except InputError as err:
            where = ", ".join(f"{k} = {v!r}" for k, v in zip(self.keys, point))
            # a key the grid (or zip) sets is its own (its value, or its name, is the problem)
            swept = [k for k in self.table_of if err.key == k or str(err.key).startswith(k + ".")
                     or str(err.key).startswith(k + "[")]
            key = (f"{self.table_of[swept[0]]}.{swept[0]}" if swept else f"base.{err.key}") \
                if err.key else "base"
            raise InputError(key, f"{err.problem}" + (f" (at grid point {where})" if where
                                                      else ""))

    def _base_profile(self):
        prof = self.base.get("profile", {})
        return prof if isinstance(prof, dict) else {}

    def check_base_keys_used(self):
        """Every base profile key must be used by at least one grid point."""
        used = set().union(*self._profile_keys)
        for name in self._base_profile():
            if name not in used:
                raise InputError(f"base.profile.{name}", "not used by any grid point")

    def task_members(self):
        """Members per task: ``members_per_task`` where the sweep file gives it, else about
        2 million layer-runs (a few tenths of a second of solver time for white noise),
        and at most 64 MB of velocity history."""
        if self.members_per_task_given:
            return self.members_per_task_given
        layers = max(self.layers)
        size = LAYER_RUNS // max(layers, 1)
        if self.velocity:
            size = min(size, 64 * 2**20 // (8 * self._history_width() * len(self.times)))
        return int(min(self.members, max(1, size)))

    def _history_width(self):
        """Values a member keeps per output time when velocities are kept: its layers, and
        with [packing] its interfaces too."""
        layers = max(self.layers)
        return layers + (layers + 1 if self.scene(0).packing is not None else 0)

    def output_bytes(self):
        """Bytes of the output's per-member arrays before compression: the observables and
        per-member scalars at every output time, and the velocities if kept."""
        per_time = len(self.observables) + 4 + (self._history_width() if self.velocity else 0)
        return self.members * self.n_points * 8 * len(self.times) * per_time

    def tasks(self):
        """``(point_index, first_member, count)`` for every task."""
        size = self.task_members()
        return [(p, first, min(size, self.members - first))
                for p in range(self.n_points) for first in range(0, self.members, size)]


def _grid_list(table, key, vals, coordinate=True):
    """The checked values of ``table.key`` (a swept key of [grid] or [zip]): a non-empty
    list of numbers, strings or booleans; where they are a coordinate, without repeats
    and, if numbers, monotonic; never a key that makes the output times."""
    name = f"{table}.{key}"
    if not isinstance(vals, list) or not vals:
        raise InputError(name, "must be a non-empty list")
    for i, v in enumerate(vals):
        if isinstance(v, (list, dict)):
            raise InputError(f"{name}[{i}]", "a swept value must be a number, string or "
                             "boolean (it becomes a coordinate); sweep whole lists as "
                             "separate sweeps or set them in base")
    if coordinate and len({json.dumps(v) for v in vals}) != len(vals):
        raise InputError(name, "has repeated values")
    numeric = [v for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if coordinate and len(numeric) == len(vals) > 1:
        steps = np.diff(np.asarray(vals, dtype=float))
        if not (np.all(steps > 0) or np.all(steps < 0)):
            raise InputError(name, "numbers must be in increasing or decreasing order (they "
                             "become a netCDF coordinate, which CF requires to be monotonic)")
    if key == "run" or key.startswith("run.") and key.split(".", 1)[1] in TIME_KEYS:
        raise InputError(name, f"the output times are shared by all grid points (they are "
                         f"the dataset's t axis): {', '.join('run.' + k for k in TIME_KEYS)} "
                         "cannot be swept (other run keys can: run.solver, run.dt, ...)")
    return vals


def _int(table, key, minimum, default=..., maximum=MAX_MEMBERS):
    if key not in table:
        if default is ...:
            raise InputError(f"sweep.{key}", "required")
        return default
    return validators.integer(table[key], f"sweep.{key}", minimum=minimum, maximum=maximum)


def load_sweep(path, progress=None, overrides=()):
    """Read and validate a sweep file; every grid point is checked before anything runs
    (``progress(done, points)`` is called while a grid of more than 2000 points is).
    ``overrides``: ``KEY=VALUE`` words (:mod:`dvf.overrides`), kept in the sweep's text."""
    spec = read_toml(path)
    pairs = override.grid_keys(override.parse(overrides))
    if pairs and override.TABLE in spec:
        raise InputError(override.TABLE, "the file has its own [overrides] table: set the keys "
                         "there or on the command line, not both")
    text = override.sweep_text(Path(path).read_text(), pairs)
    sw = Sweep(read_toml_text(text) if pairs else spec, text, progress=progress)
    sw.check_base_keys_used()
    # the largest task's outputs must fit in memory: refused here, not in a worker
    big = int(np.argmax(sw.layers))
    check_output_memory(sw.scene(big), sw.task_members(), velocity=sw.velocity)
    return sw


def read_toml_text(text):
    return parse_toml(text, "sweep text")
