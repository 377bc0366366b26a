"""Ensemble sweeps: a grid of scenes, many members each, run as dask tasks, stored as netCDF.

A sweep file (TOML) has ``[sweep]`` (``name``, ``members`` per grid point,
master ``seed``, optional ``members_per_task``), ``[base]`` (a scene table),
``[grid]`` (scene keys, dotted for nested ones such as ``"profile.kind"``,
each a non-empty list; the sweep is their Cartesian product) and optionally
``[output]`` (``observables``: which count observables to keep, default all;
``velocity = true`` to keep every member's velocity profile at every output
time as well). The output times come from ``base.run`` and are the same at
every grid point.

Member ``k`` of grid point ``p`` (flat index, C order over the grid keys as
written) draws its profile from ``SeedSequence(seed, spawn_key=(p, k))``
(:func:`dvf.profiles.member_seeds`), so a result depends only on the master
seed, the grid point and the member index: not on workers, chunking or
interruptions.

Each task returns its arrays to the process that runs the sweep, which appends
them to the sweep's journal (``OUT.parts/journal.dvfj``, one file however many
tasks: :mod:`dvf.study.journal`) and into the output's arrays as they arrive;
a rerun skips the tasks the journal holds, so a killed sweep loses nothing
finished, and once the last task is in only the output's write is left
(:func:`write_output`: the memory it needs is the output's count arrays;
velocity histories are copied from the journal block by block). ``OUT``
carries the scene of every grid point as it was run (``scene``, JSON) and the point's index
``point``, so fits and reports read the dataset alone (:func:`grid_of`).

In the dataset each grid key is a dimension with a coordinate named as a valid
identifier (``profile.kind`` -> ``profile_kind``, :func:`dvf.store.dim_name`),
the key itself in the coordinate's ``dvf_key`` attribute:
``ds.sel(profile_kind="white", layers=1000)``.
"""

import functools
import hashlib
import itertools
import json
import os
import re
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from .. import profiles, store, validators
from .._version import __version__
from . import journal
from ..api import check_output_memory, run_members
from ..errors import InputError, RunError
from ..observables import SCHEMA
from ..scene import (BYTES_PER_LAYER, Scene, available_memory, parse_toml, read_toml,
                     require_memory)

SWEEP_KEYS = ("sweep", "base", "grid", "output")
SWEEP_TABLE_KEYS = ("name", "members", "seed", "members_per_task")
OUTPUT_KEYS = ("observables", "velocity")
OBSERVABLES = tuple(obs.name for obs in SCHEMA)
SCENE_ATTRS = store.attrs("scene of the grid point", comment="the scene of the grid point "
                          "as it was run, as JSON")
POINT_ATTRS = store.attrs("grid point index", "1", "flat index p of the grid point, C order "
                          "over the grid keys; its members' seeds are "
                          "SeedSequence(seed, spawn_key=(p, k))")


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
        self.members_per_task = _int(sw, "members_per_task", 1, default=None)
        grid = spec.get("grid", {})
        if not isinstance(grid, dict):
            raise InputError("grid", "must be a table of lists")
        self.keys = list(grid)
        self.values = []
        for key in self.keys:
            vals = grid[key]
            if not isinstance(vals, list) or not vals:
                raise InputError(f"grid.{key}", "must be a non-empty list")
            for i, v in enumerate(vals):
                if isinstance(v, (list, dict)):
                    raise InputError(f"grid.{key}[{i}]", "a grid value must be a number, string "
                                     "or boolean (it becomes a coordinate); sweep whole lists "
                                     "as separate sweeps or set them in base")
            if len({json.dumps(v) for v in vals}) != len(vals):
                raise InputError(f"grid.{key}", "has repeated values")
            numeric = [v for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)]
            if len(numeric) == len(vals) > 1:
                steps = np.diff(np.asarray(vals, dtype=float))
                if not (np.all(steps > 0) or np.all(steps < 0)):
                    raise InputError(f"grid.{key}", "numbers must be in increasing or "
                                     "decreasing order (they become a netCDF coordinate, "
                                     "which CF requires to be monotonic)")
            if key == "run" or key.startswith("run."):
                raise InputError(f"grid.{key}", "the output times are shared by all grid "
                                 "points: run keys cannot be swept")
            self.values.append(vals)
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
        self.layers, self._profile_keys = [], []
        if validate:
            show = progress is not None and self.n_points > 2000
            for k, point in enumerate(self.points()):
                sc = self._scene(point)
                self.layers.append(sc.layers)
                self._profile_keys.append(set(sc.source.get("profile", {})))
                if show and (k % 500 == 499 or k == self.n_points - 1):
                    progress(k + 1, self.n_points)
        self.times = self.scene(0).times
        # the sweep process holds every member's observables and counts (_Assembly)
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
        # base profile keys that this point's profile kind does not use are dropped
        prof = table.get("profile")
        if isinstance(prof, dict) and prof.get("kind") in profiles.KINDS:
            _, spec = profiles.KINDS[prof["kind"]]
            allowed = {"kind"} | {name for name, _, _ in spec}
            swept = {k.split(".", 1)[1] for k in self.keys if k.startswith("profile.")}
            for name in list(prof):
                if name not in allowed and name not in swept and name in self._base_profile():
                    del prof[name]
        try:
            return Scene.from_dict(table)
        except InputError as err:
            where = ", ".join(f"{k} = {v!r}" for k, v in zip(self.keys, point))
            # a key the grid sets is the grid's (its value, or its name, is the problem)
            swept = [k for k in self.keys if err.key == k or str(err.key).startswith(k + ".")
                     or str(err.key).startswith(k + "[")]
            key = (f"grid.{swept[0]}" if swept else f"base.{err.key}") if err.key else "base"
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

    def chunk(self):
        """Members per task: about 2 million layer-runs (a few tenths of a second of
        solver time for white noise), and at most 64 MB of velocity history."""
        if self.members_per_task:
            return self.members_per_task
        layers = max(self.layers)
        size = LAYER_RUNS // max(layers, 1)
        if self.velocity:
            size = min(size, 64 * 2**20 // (8 * layers * len(self.times)))
        return int(min(self.members, max(1, size)))

    def tasks(self):
        """``(point_index, first_member, count)`` for every task."""
        size = self.chunk()
        return [(p, first, min(size, self.members - first))
                for p in range(self.n_points) for first in range(0, self.members, size)]


#: layer-runs (members x layers) of a task that :meth:`Sweep.chunk` aims at
LAYER_RUNS = 2_000_000
#: layer-runs that :func:`groups` fills a dask task with: a few tens of ms of solver
#: time, so that a Ctrl-C or a lost worker finds short tasks
GROUP_RUNS = 200_000
#: the most tasks :func:`groups` puts into one dask task
GROUP_MAX = 64


def groups(sweep, tasks, workers):
    """``tasks`` in dask tasks of several each, so that small ones do not each pay dask's
    fixed cost (a few ms): consecutive tasks up to :data:`GROUP_RUNS` layer-runs and
    :data:`GROUP_MAX` tasks, and at least four dask tasks per worker where there are
    enough tasks. A task sized by :meth:`Sweep.chunk` fills a dask task alone."""
    most = int(min(GROUP_MAX, max(1, -(-len(tasks) // (4 * max(workers, 1))))))
    out, group, runs = [], [], 0
    for task in tasks:
        work = task[2] * sweep.layers[task[0]]
        if group and (len(group) == most or runs + work > GROUP_RUNS):
            out.append(group)
            group, runs = [], 0
        group.append(task)
        runs += work
    return out + ([group] if group else [])


#: the most members per point and grid points a sweep may have (every run is a task's
#: share of the journal and of the output's arrays)
MAX_MEMBERS, MAX_POINTS = 10**9, 10**6


def _int(table, key, minimum, default=..., maximum=MAX_MEMBERS):
    if key not in table:
        if default is ...:
            raise InputError(f"sweep.{key}", "required")
        return default
    return validators.integer(table[key], f"sweep.{key}", minimum=minimum, maximum=maximum)


def load_sweep(path, progress=None):
    """Read and validate a sweep file; every grid point is checked before anything runs
    (``progress(done, points)`` is called while a grid of more than 2000 points is)."""
    spec = read_toml(path)
    text = Path(path).read_text()
    sw = Sweep(spec, text, progress=progress)
    sw.check_base_keys_used()
    # the largest task's outputs must fit in memory: refused here, not in a worker
    big = int(np.argmax(sw.layers))
    check_output_memory(sw.scene(big), sw.chunk(), velocity=sw.velocity)
    return sw


def parts_dir(output):
    return Path(str(output) + ".parts")


def journal_of(folder):
    """The journal of the parts folder ``folder`` (:mod:`dvf.study.journal`); refused
    where its name, or that of its rewrite, holds something other than a file."""
    path = Path(folder) / journal.NAME
    for name in (path, path.with_name(journal.NAME + ".tmp")):
        if name.is_symlink() or (name.exists() and not name.is_file()):
            raise InputError(str(name), "is not a regular file (dvf keeps a sweep's "
                             "journal there): move it away")
    return journal.Journal(path)


def _acceptor(sweep):
    """Whether a journal record that reads back intact is a task of ``sweep`` by this
    code, with the member indices of its task: what :meth:`Journal.scan` asks."""
    plan = set(sweep.tasks())
    code = store.code_digest()

    def accept(header, members):
        task = tuple(header.get("task", ()))
        if not (task in plan and header.get("sweep_sha256") == sweep.digest
                and header.get("dvf_code_sha256") == code):
            return False
        if members is None:  # a failure note
            return True
        _, first, count = task
        names = {spec[0] for spec in header.get("arrays", [])}
        return (np.array_equal(members, np.arange(first, first + count))
                and set(sweep.observables) <= names and "convergence_time" in names
                and sweep.velocity == ("velocity" in names))
    return accept


def scan(sweep, folder, repair=False):
    """The journal of ``folder`` read against ``sweep``: ``(done, failed, bad)``, the
    records of finished tasks (task -> Record), of tasks whose last attempt failed and
    the count of records that did not verify (recomputed)."""
    records, bad = journal_of(folder).scan(_acceptor(sweep), repair=repair)
    done, failed = {}, {}
    for rec in records:
        if rec.status == "done":
            done[rec.task] = rec
            failed.pop(rec.task, None)
        elif rec.task not in done:
            failed[rec.task] = rec
    return done, failed, bad


def task_arrays(sw, scene, task):
    """Run the members of ``task`` on ``scene``: the arrays of its journal record."""
    p, first, count = task
    res = run_members(scene, seed=sw.seed, members=count, first=first, point=p,
                      velocity=sw.velocity, events=False)
    return store.ensemble_arrays(res, np.arange(first, first + count), sw.observables)


@functools.lru_cache(maxsize=4)
def _worker_sweep(text):
    """The sweep of ``text``, parsed once per worker process (tasks carry only the text)."""
    return Sweep(read_toml_text(text), text, validate=False)


def run_tasks(text, tasks):
    """Run tasks of the sweep ``text`` on a worker; returns the SHA-256 of the worker's
    dvf code and, in order, each task's arrays or, where it raised, the ``repr`` of its
    exception (one task's failure is its own, not its group's)."""
    sw = _worker_sweep(text)
    out = []
    for task in tasks:
        try:
            out.append(task_arrays(sw, sw.scene(task[0]), task))
        except Exception as err:  # noqa: BLE001 -- reported with its task, as dask would
            out.append(repr(err))
    return store.code_digest(), out


def _header(sweep, task, status, **extra):
    return {"task": list(task), "status": status, "sweep_sha256": sweep.digest,
            "dvf_code_sha256": store.code_digest(), **extra}


def warm_writer():
    """Pay the one-off cost of the first dataset and netCDF write in this process (about
    0.6 s: xarray looks for the array libraries it supports on its first variable, netCDF4
    and HDF5 start up on the first file), so that it does not fall on the output's write.
    """
    with tempfile.TemporaryDirectory() as tmp:
        store.write_netcdf(xr.Dataset({"x": ("member", np.zeros(1))}), Path(tmp) / "warm.nc")


def read_toml_text(text):
    return parse_toml(text, "sweep text")


#: the files dvf makes in a parts folder (``--restart`` removes these and nothing else;
#: part files and failure notes are those of dvf before the journal)
OWN_FILES = re.compile(r"journal\.dvfj(\.tmp)?|p\d{5}_m\d{7}\.(nc|failed)|sweep\.json(\.tmp)?"
                       r"|\.p\d{5}_m\d{7}\.nc\..*\.part")


def _clear(folder):
    """Remove what dvf made in the parts folder; anything else stays (and so the folder)."""
    for path in folder.iterdir():
        if OWN_FILES.fullmatch(path.name) and path.is_file() and not path.is_symlink():
            path.unlink()
    try:
        folder.rmdir()
    except OSError:  # files dvf did not make are left where they are
        pass


def _remove_temporaries(output):
    """Temporary files of writes that a kill interrupted: the output's, the journal's
    rewrite (the caller holds the lock)."""
    out = Path(output)
    (parts_dir(output) / (journal.NAME + ".tmp")).unlink(missing_ok=True)
    for path in (out.parent if str(out.parent) else Path(".")).glob(f".{out.name}.*.part"):
        if path.is_file() and not path.is_symlink():  # what dvf's writes leave, nothing else
            path.unlink(missing_ok=True)


def check_parts_dir(output):
    """Refuse a parts folder path that holds something other than a folder, or whose
    manifest or journal names hold something other than files."""
    folder = parts_dir(output)
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise InputError(str(folder), "exists and is not a folder (dvf keeps a sweep's parts "
                         "there): move it away")
    manifest = folder / "sweep.json"
    if manifest.is_symlink() or (manifest.exists() and not manifest.is_file()):
        raise InputError(str(manifest), "is not a regular file (dvf keeps the sweep's "
                         "manifest there): move it away")
    journal_of(folder)  # refuses journal names that are not files
    return folder


def check_output_is_ours(sweep, output, restart=False):
    """Refuse an ``output`` that exists and is not this sweep's dataset made by this code
    (another sweep's, a ``dvf run`` dataset, a fits file, any file), unless ``restart``."""
    from ..outputs import describe, read_dataset_facts

    if restart or not Path(output).is_file() or complete(sweep, output):
        return
    raise InputError(str(output), f"exists and holds "
                     f"{describe(read_dataset_facts(output))}, not this sweep's output "
                     "(its sweep file or dvf's code differ): give another name, or "
                     "--restart to replace it")


def prepare(sweep, output, restart=False):
    """Make the parts folder; refuse a changed sweep for an existing output unless ``restart``.

    The caller holds the output's lock (:class:`dvf.store.OutputLock`). Temporary
    files of killed writes are removed here.
    """
    check_output_is_ours(sweep, output, restart)
    folder = check_parts_dir(output)
    manifest = folder / "sweep.json"
    if folder.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError, RecursionError):
            old = None
        if not isinstance(old, dict) or not isinstance(old.get("digest"), str):
            # no manifest, or one dvf cannot read (a kill between the folder and the
            # manifest, or a damaged file): the journal says whose parts these are; its
            # records of this sweep by this code are kept, and the manifest written anew
            done, failed, _ = scan(sweep, folder)
            book = journal_of(folder).path
            empty = not book.exists() or not (done or failed) and book.stat().st_size == 0
            if done or failed or empty:
                manifest.unlink(missing_ok=True)
                old = {"digest": sweep.digest, "code": store.code_digest()}
            else:
                old = {}
        problem = None
        if old.get("digest") != sweep.digest:
            problem = "exists for a different sweep file"
        elif old.get("code") != store.code_digest():
            # parts of other code would be mixed with new ones: not one computation
            problem = (f"has parts made by other dvf code (dvf {old.get('dvf_version', '?')}, "
                       "source changed since)")
        if problem:
            if not restart:
                raise InputError(str(output), f"{problem}; use --restart to discard its "
                                 "parts and start again")
            _clear(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _remove_temporaries(output)
    if not manifest.exists():
        tmp = manifest.with_suffix(".json.tmp")
        tmp.write_text(json.dumps({"digest": sweep.digest, "text": sweep.text,
                                   "dvf_version": __version__, "code": store.code_digest()}))
        tmp.replace(manifest)
    return folder


def status(output):
    """Task counts of a sweep from its journal: ``{"done", "pending", "failed", "bad",
    "tasks", "members_done", "members"}``; ``done``, ``pending`` and ``failed`` add up to
    the tasks, and ``bad`` counts the journal's records that did not verify (their tasks
    are pending, and recomputed on the next run); ``combined`` says the output is the
    sweep's finished dataset, which then holds every task whatever the journal lacks (a
    kill during the clean-up of the parts: a rerun without kept parts recomputes
    nothing). Reads the whole journal; without a manifest, a finished output's counts
    are all done."""
    folder = check_parts_dir(output)
    manifest = folder / "sweep.json"
    finished = _finished_sweep(output)

    def all_done(sw):
        tasks = sw.tasks()
        members = sum(t[2] for t in tasks)
        return {"done": len(tasks), "pending": 0, "failed": 0, "bad": 0, "tasks": len(tasks),
                "members_done": members, "members": members, "combined": True}

    try:
        text = json.loads(manifest.read_text())["text"]
        sw = Sweep(read_toml_text(text), text)
    except (OSError, ValueError, KeyError, TypeError, RecursionError, InputError) as err:
        if finished is not None:
            return all_done(finished)
        if not folder.exists():
            raise InputError(str(output), "no sweep parts here (nothing started)") from None
        if not manifest.exists():
            raise InputError(str(manifest), "is missing; rerun the sweep: it resumes from "
                             "the journal's records of its sweep file") from None
        raise InputError(str(manifest), f"is not a manifest dvf can read "
                         f"({type(err).__name__}); rerun the sweep: it resumes from the "
                         "journal's records of its sweep file") from None
    done, failed, bad = scan(sw, folder)
    tasks = sw.tasks()
    return {"done": len(done), "pending": len(tasks) - len(done) - len(failed),
            "failed": len(failed), "bad": bad, "tasks": len(tasks),
            "members_done": sum(t[2] for t in done), "members": sum(t[2] for t in tasks),
            "combined": complete(sw, output)}


def _output_attrs(output):
    """The global attributes of the dataset at ``output`` (None: none there, or not
    netCDF, or truncated)."""
    if not Path(output).is_file():
        return None
    try:
        with store.NETCDF_LOCK, xr.open_dataset(output) as ds:
            return dict(ds.attrs)
    except Exception:  # not netCDF, truncated
        return None


def _made_by(attrs, sweep):
    """Whether dataset attributes ``attrs`` are those of ``sweep``'s output by this code."""
    return (attrs is not None and attrs.get("sweep_sha256") == sweep.digest
            and attrs.get("dvf_code_sha256") == store.code_digest())


def _finished_sweep(output):
    """The sweep of a finished output whose parts were removed, or None."""
    attrs = _output_attrs(output)
    text = attrs.get("sweep") if attrs else None
    if not isinstance(text, str):
        return None
    try:
        sw = Sweep(read_toml_text(text), text)
    except (ValueError, KeyError, TypeError, InputError):  # not a sweep dvf can read
        return None
    return sw if _made_by(attrs, sw) else None


class _Assembly:
    """The output's per-member arrays (grid..., member, ...), filled task by task as
    results arrive; velocity histories stay in the journal, and only their records are
    kept (:func:`write_output` copies them into the output block by block)."""

    def __init__(self, sweep):
        self.sweep = sweep
        self.shape = sweep.shape + (sweep.members,)
        self.arrays, self.velocity = {}, {}

    def add(self, task, arrays, record):
        p, first, count = task
        at = (np.unravel_index(p, self.sweep.shape) if self.sweep.keys else ()) + (
            slice(first, first + count),)
        for name, a in arrays.items():
            if name in ("member", "velocity"):
                continue
            if name not in self.arrays:
                self.arrays[name] = np.zeros(self.shape + a.shape[1:], dtype=a.dtype)
            self.arrays[name][at] = a
        if self.sweep.velocity:
            self.velocity[task] = record

    def variables(self):
        """The per-member variables (every task's members filled: a sweep cannot swap
        solvers or friction laws between points, so all its records hold one set)."""
        out = {}
        for name, a in self.arrays.items():
            dims = tuple(self.sweep.dims) + store.MEMBER_DIMS[:a.ndim - len(self.sweep.dims)]
            out[name] = xr.Variable(dims, a, store.member_attrs(name))
        return out


def _velocity(sweep, book, records):
    """The velocity (grid..., member, t, layer) as a dask array over the journal's
    records, each a block read from the file when it is written, NaN beyond a point's
    last layer."""
    import dask.array as da

    nt, n_max = len(sweep.times), max(sweep.layers)
    whole = book.mapped()
    by_point = [[] for _ in range(sweep.n_points)]
    for task in sweep.tasks():
        by_point[task[0]].append(task)
    for p, tasks in enumerate(by_point):
        blocks = []
        for task in tasks:
            rec = records[task]
            v = book.view(rec, "velocity", whole)
            block = da.from_array(v, chunks=v.shape, name=f"journal-velocity-{rec.payload_at}")
            if v.shape[2] < n_max:
                pad = da.full((v.shape[0], nt, n_max - v.shape[2]), np.nan, chunks=-1)
                block = da.concatenate([block, pad], axis=2)
            blocks.append(block)
        by_point[p] = da.concatenate(blocks, axis=0)
    return da.stack(by_point).reshape(sweep.shape + (sweep.members, nt, n_max))


def _scene_texts(sweep):
    """Every point's scene as run, as JSON (0.5 ms a point: built while tasks run)."""
    return np.array([sweep.scene(p).to_json() for p in range(sweep.n_points)], dtype=object)


def write_output(sweep, asm, book, output, history, scenes=None):
    """Write the sweep's dataset, dimensions (grid keys..., member, t), from the arrays
    filled as tasks finished (:class:`_Assembly`) and, for velocity, the journal
    ``book``; a point with fewer layers has NaN beyond its last one. ``scenes``: the
    points' :func:`_scene_texts`, if made already."""
    dims = list(sweep.dims)
    data = asm.variables()
    coords = {dim: xr.Variable(dim, np.asarray(values), grid_attrs(key))
              for key, dim, values in zip(sweep.keys, sweep.dims, sweep.values)}
    coords["member"] = store.member_coord(np.arange(sweep.members))
    coords[store.TIME] = store.time_coord(sweep.times)
    if sweep.velocity:
        coords["layer"] = store.layer_coord(max(sweep.layers))
        data["velocity"] = xr.Variable(dims + ["member", store.TIME, "layer"],
                                       _velocity(sweep, book, asm.velocity),
                                       store.member_attrs("velocity"))
    scenes = _scene_texts(sweep) if scenes is None else scenes
    data["scene"] = xr.Variable(dims, scenes.reshape(sweep.shape), SCENE_ATTRS)
    data["point"] = xr.Variable(dims, np.arange(sweep.n_points, dtype=np.int32)
                                .reshape(sweep.shape), POINT_ATTRS)
    attrs = {"title": f"dvf sweep {sweep.name}", "Conventions": store.CONVENTIONS,
             "source": store.SOURCE, "history": history, "dvf_version": __version__,
             "dvf_code_sha256": store.code_digest(), "sweep": sweep.text,
             "sweep_sha256": sweep.digest, "seed": sweep.seed, "members": sweep.members}
    if "max_inertial_number" in data:
        warning = store.inertial_number_warning(float(np.max(data["max_inertial_number"])))
        if warning:
            attrs["inertial_number_warning"] = warning
    return store.write_netcdf(xr.Dataset(data, coords=coords, attrs=attrs), output)


#: what a swept scene key is, for its coordinate: key -> (long_name, units); keys not
#: here (strings, flags) get the key itself as long name and no units
KEY_META = {
    "layers": ("layer count", "1"), "width": ("layer width", "m"),
    "density": ("layer density", "kg m-3"), "pressure": ("pressure at plate A", "Pa"),
    "gravity": ("gravity", "m s-2"), "tilt": ("angle between the flow and gravity", "degree"),
    "mu_d": ("dynamic friction coefficient", "1"), "mu_s": ("static friction coefficient", "1"),
    "friction.mu_2": ("mu(I) at large I", "1"), "friction.i_0": ("mu(I) midpoint I", "1"),
    "friction.grain_size": ("grain diameter", "m"),
    "friction.solid_fraction": ("solid fraction", "1"),
    "profile.mean": ("mean initial velocity", "m s-1"),
    "profile.amplitude": ("initial velocity amplitude", "m s-1"),
    "profile.hurst": ("Hurst exponent of the initial profile", "1"),
    "profile.correlation": ("correlation length of the initial profile", "m"),
    "profile.seed": ("profile seed", "1"),
}


def grid_attrs(key):
    """Attributes of the coordinate of the swept scene key ``key``: its name, units and
    the key itself (``dvf_key``)."""
    name, units = KEY_META.get(key, (key, None))
    return store.attrs(name[:store.LONG_NAME_MAX], units, comment=f"the scene key {key} of "
                       "the sweep's grid", dvf_key=key)


def complete(sweep, output):
    """Whether ``output`` is this sweep's finished dataset, made by this code (a rerun
    then has nothing to do, whether or not the parts were kept)."""
    return _made_by(_output_attrs(output), sweep)


def finished(sweep, output):
    """Whether a run of ``sweep`` into ``output`` has nothing to do: the output is complete
    and its parts were removed (where parts remain, the journal is verified and the output
    written again)."""
    return complete(sweep, output) and not parts_dir(output).exists()


def _gather(client, futures, timeout=None):
    """The results of finished ``futures``; with ``timeout``, each waited for at most that
    long (a worker that left with a result makes the scheduler recompute it, which with
    no workers would never end), else TimeoutError."""
    if timeout is None:
        return client.gather(futures)
    return [fut.result(timeout=timeout) for fut in futures]


class _WorkerWatch:
    """While a sweep waits on a scheduler's workers: if none is left, say so (``echo``)
    and wait ``timeout`` s for one; then give up on the tasks (``running`` cleared, so the
    loop over them ends) and mark the watch ``lost``."""

    def __init__(self, client, running, timeout, echo):
        import threading

        self.client, self.running, self.timeout, self.echo = client, running, timeout, echo
        self.lost, self.stop = False, threading.Event()
        self.thread = threading.Thread(target=self._watch, daemon=True)
        self.thread.start()

    def _workers(self):
        try:
            return len(self.client.scheduler_info().get("workers", {}))
        except Exception:  # the scheduler itself gone: no workers either
            return 0

    def _watch(self):
        import time

        since = None
        while not self.stop.wait(1.0):
            if self._workers():
                since = None
                continue
            if since is None:
                since = time.monotonic()
                if self.echo is not None:
                    self.echo(f"dvf: the scheduler has no workers; waiting up to "
                              f"{self.timeout:g} s for one to join")
            elif time.monotonic() - since > self.timeout:
                self.lost = True
                self.running.clear()
                return

    def close(self):
        self.stop.set()


def run(sweep, output, *, client, history, progress=None, restart=False, keep_parts=True,
        worker_timeout=None, echo=None):
    """Run the pending tasks on a dask ``client`` and write the output; returns
    ``(path, failures)``.

    Tasks return their arrays; this process appends each to the journal as it arrives
    (:mod:`dvf.study.journal`) and into the output's arrays, so that once the last task
    is in, only the output's write is left. ``progress(finished_runs, total_runs,
    work_share)`` is called as tasks finish (failed ones included, so the count reaches
    the total); ``work_share`` weighs each run by its point's layer count (events, and
    steps' cost, grow in proportion), so a bar over it keeps its ETA across points of
    very different size. Without ``keep_parts`` the parts folder is removed once the
    output is written (only what dvf made in it). An output that is already this
    sweep's finished dataset, its parts removed (:func:`finished`), is left as it is,
    unless ``restart``. With ``worker_timeout``, a scheduler left without workers is
    waited for that long (``echo`` says so), then an InputError naming ``--scheduler``
    ends the run with the finished tasks kept.
    """
    from dask.distributed import as_completed

    def nothing_to_run():
        if progress is not None:
            total = sweep.members * sweep.n_points
            progress(total, total, 1.0)
        return Path(output), []

    if not restart and finished(sweep, output):
        return nothing_to_run()
    folder = prepare(sweep, output, restart=restart)
    book = journal_of(folder)
    tasks = sweep.tasks()
    done, _, _ = scan(sweep, folder, repair=True)
    if not restart and not keep_parts and complete(sweep, output) and len(done) < len(tasks):
        # the output holds every task and the journal no longer does (a kill during the
        # clean-up of the parts): nothing to recompute, only the clean-up to finish (with
        # the parts kept, the missing records are recomputed: the journal is repaired)
        _clear(folder)
        return nothing_to_run()
    asm = _Assembly(sweep)
    for (task, rec), arrays in zip(done.items(),
                                   book.read_all(list(done.values()), exclude=("velocity",))):
        asm.add(task, arrays, rec)
    pending = [t for t in tasks if t not in done]
    total = sum(t[2] for t in tasks)
    finished_runs = total - sum(t[2] for t in pending)
    weight = {t: t[2] * (sweep.layers[t[0]] if sweep.layers else 1) for t in tasks}
    work_total = float(sum(weight.values()))
    work = work_total - sum(weight[t] for t in pending)
    if progress is not None:
        progress(finished_runs, total, work / work_total)
    failures, scenes = [], None
    with book:
        if pending:
            batches = groups(sweep, pending, len(client.scheduler_info().get("workers", {})))
            futures = client.map(run_tasks, [sweep.text] * len(batches), batches, retries=2,
                                 pure=False)
            tasks_of = {fut.key: batch for fut, batch in zip(futures, batches)}
            # while the first tasks run, so that the output's write does not wait for them:
            # the first netCDF write in this process and the points' scenes
            warm_writer()
            scenes = _scene_texts(sweep)
            running = as_completed(futures)
            del futures  # each future is let go once its results are in the journal
            watch = None if worker_timeout is None else _WorkerWatch(
                client, running, worker_timeout, echo)
            for arrived in running.batches():
                good = [fut for fut in arrived if fut.status == "finished"]
                try:
                    results = dict(zip((fut.key for fut in good),
                                       _gather(client, good, worker_timeout)))
                except TimeoutError:  # their worker left with the results: none to wait on
                    watch.lost = True
                    break
                for fut in arrived:
                    batch = tasks_of.pop(fut.key)
                    code, outcomes = results.pop(fut.key, (None, None))
                    if outcomes is None:  # the group itself failed (dask's retries spent)
                        outcomes = [repr(fut.exception())] * len(batch)
                    elif code != store.code_digest():  # results of two builds are not one
                        outcomes = [f"the worker runs other dvf code (dvf source SHA-256 "
                                    f"{code[:12]}..., here {store.code_digest()[:12]}...): "
                                    "install this dvf on the workers"] * len(batch)
                    for task, arrays in zip(batch, outcomes):
                        if isinstance(arrays, str):
                            point = dict(zip(sweep.keys, sweep.points()[task[0]]))  # as written
                            failures.append((point, task, arrays))
                            book.append(_header(sweep, task, "failed", point=point,
                                                error=arrays))
                        else:
                            asm.add(task, arrays, book.append(_header(sweep, task, "done"),
                                                              arrays))
                        finished_runs += task[2]
                        work += weight[task]
                        if progress is not None:
                            progress(finished_runs, total, work / work_total)
                del arrived, good, results
            if watch is not None:
                watch.close()
                if watch.lost:
                    raise InputError("--scheduler", f"the scheduler's workers left and none "
                                     f"joined within {worker_timeout:g} s "
                                     f"(--worker-timeout); {kept(sweep, output)} of "
                                     f"{len(tasks)} tasks kept: rerun to resume")
    if failures:
        return None, failures
    out = write_output(sweep, asm, book, output, history, scenes)
    if not keep_parts:
        _clear(folder)
    return out, []


def kept(sweep, output):
    """How many of ``sweep``'s tasks are finished in the journal of ``output``."""
    return len(scan(sweep, parts_dir(output))[0])


def local_cluster(workers, threads_per_worker=1):
    """A local dask cluster of worker processes whose scheduler, workers and dashboard
    listen on 127.0.0.1 only (nothing on this machine's other interfaces), and which
    leave Ctrl-C to this process."""
    import threading

    from dask.distributed import LocalCluster

    def start():
        return LocalCluster(n_workers=workers, threads_per_worker=threads_per_worker,
                            processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0")

    if threading.current_thread() is not threading.main_thread():
        return start()
    with _ctrl_c_deferred():
        cluster = start()
    return cluster


class _ctrl_c_deferred:
    """Ctrl-C ignored here while the cluster starts, so that the worker processes inherit
    the disposition (Ctrl-C then reaches this process alone, which ends them), yet not
    lost: a watcher process in the same process group catches the terminal's SIGINT and
    tells this one (SIGUSR1), which raises KeyboardInterrupt as the block ends."""

    def __enter__(self):
        import signal

        self.seen = False
        self.old_usr1 = signal.signal(signal.SIGUSR1, self._seen)
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:  # the watcher: wait for SIGINT, or for the parent to go
            try:
                signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
                while os.getppid() == parent:
                    got = signal.sigtimedwait({signal.SIGINT, signal.SIGTERM}, 0.2)
                    if got is not None:
                        if got.si_signo == signal.SIGINT:
                            os.kill(parent, signal.SIGUSR1)
                        break
            finally:
                os._exit(0)
        self.watcher = pid
        self.old_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
        return self

    def _seen(self, *args):
        self.seen = True

    def __exit__(self, *exc):
        import signal

        signal.signal(signal.SIGINT, self.old_int)
        try:
            os.kill(self.watcher, signal.SIGTERM)
            os.waitpid(self.watcher, 0)
        except (ProcessLookupError, ChildProcessError):
            pass
        signal.signal(signal.SIGUSR1, self.old_usr1)
        if self.seen and exc[0] is None:
            raise KeyboardInterrupt


def run_file(path, output, *, client=None, workers=2, restart=False, history=None,
             progress=None, keep_parts=True):
    """Run the sweep file ``path`` into ``output`` and return ``(sweep, dataset)``.

    The Python entry point for studies: on ``client`` (a ``dask.distributed``
    client), or on a local cluster of ``workers`` processes started and stopped
    here. Holds the output's lock while it runs (:class:`dvf.store.OutputLock`).
    Resumes like ``dvf sweep``; raises :class:`RuntimeError` if a task keeps failing.
    """
    from dask.distributed import Client

    sw = load_sweep(path)
    history = history or f"dvf.study.sweep.run_file({str(path)!r})"
    with store.OutputLock(output):
        if client is None:
            with local_cluster(workers) as cluster, Client(cluster) as own:
                out, failures = run(sw, output, client=own, history=history,
                                    progress=progress, restart=restart,
                                    keep_parts=keep_parts)
        else:
            out, failures = run(sw, output, client=client, history=history,
                                progress=progress, restart=restart, keep_parts=keep_parts)
    if failures:
        point, task, err = failures[0]
        raise RuntimeError(f"sweep {sw.name}: {len(failures)} task(s) failed; first at "
                           f"{point}: {err}")
    with xr.open_dataset(out) as ds:
        return sw, ds.load()


class Grid:
    """The grid of a sweep dataset, read from the dataset alone (:func:`grid_of`).

    ``keys`` (the scene keys, as in the sweep file), ``dims`` (their names in the
    dataset, valid identifiers), ``values``, ``points()`` in C order,
    ``scene(p)`` the scene of point ``p`` as run, ``point_index(p)`` its seed
    index; ``name``, ``members``, ``seed``, ``text``, ``digest`` of the sweep.
    """

    def __init__(self, ds):
        self.dims = [d for d in ds["convergence_time"].dims if d != "member"]
        self.keys = [ds[d].attrs.get("dvf_key", d) for d in self.dims]
        self.values = [ds[d].values.tolist() for d in self.dims]
        self.shape = tuple(len(v) for v in self.values)
        self.text = ds.attrs["sweep"]
        self.digest = ds.attrs.get("sweep_sha256", "")
        self.seed = int(ds.attrs.get("seed", 0))
        self.members = int(ds.attrs.get("members", ds.sizes["member"]))
        self.name = str(read_toml_text(self.text).get("sweep", {}).get("name", "sweep"))
        self._tables = ds["scene"].values.reshape(-1)
        self._index = ds["point"].values.reshape(-1)
        self._scenes = {}

    def points(self):
        return list(itertools.product(*self.values)) if self.keys else [()]

    def scene(self, p):
        if p not in self._scenes:
            self._scenes[p] = Scene.from_dict(json.loads(str(self._tables[p])))
        return self._scenes[p]

    def point_index(self, p):
        return int(self._index[p])


def grid_of(ds):
    """The :class:`Grid` of a sweep dataset (InputError if it is not one dvf can read)."""
    if not ds.attrs.get("sweep"):
        raise InputError("dataset", "not a dvf sweep dataset (no 'sweep' attribute)")
    if "scene" not in ds or "point" not in ds or store.TIME not in ds.dims:
        raise InputError("dataset", "made by an older dvf (no per-point scenes, or a time "
                         "dimension not named t); rerun its sweep with --restart to combine "
                         "it anew")
    return Grid(ds)


def _calibration_scene(sweep, p, layers):
    """The scene of point ``p`` at ``layers`` layers (None where the profile fixes N)."""
    table = json.loads(sweep.scene(p).to_json())
    if table["profile"].get("kind") == "values" or isinstance(table.get("density"), list) \
            or any(isinstance(table.get(k), list) for k in ("mu_d", "mu_s")):
        return None
    table["layers"] = layers
    try:
        return Scene.from_dict(table)
    except InputError:
        return None


def plan(sweep, workers=2, calibrate=True, worker_memory=None):
    """What a sweep will cost, before it runs: a dict of points, tasks, members per task,
    bytes per task and of the output (uncompressed), and seconds of compute.

    The run time comes from a short calibration on this machine, real tasks run
    here into a temporary journal (scene, members, record appended):

    - a task of one member and of four at the point with the fewest layers give the
      fixed cost of a task (its scene, arrays and journal record) and of a member;
    - one member at the point with the most layers, at up to 20 000 layers (and at
      up to 200 000 where the grid goes beyond: the cost of an event grows with N
      as the stack leaves the caches, and is extrapolated as a power of N from
      these two), gives events per layer and seconds per event;
    - writing a one-member dataset gives the fixed cost of the output's write, and
      its bytes are taken at :data:`WRITE_RATE`.

    Every point is then costed as its tasks' fixed costs plus ``members x (member
    cost + layers x events/layer x s/event)``, its events taken as proportional to
    its layers (the merge-only channels' N - 1; scenes that split cost more, and the
    estimate is then low). ``seconds`` is the total over the workers and
    ``wall_seconds`` the elapsed time: the kernels' loading (timed here), the tasks
    shared over ``workers``, then the output's write, which runs in this process. Not
    counted: the local cluster's start (a few seconds) and dask's scheduling (about
    1.5 ms a task, small tasks sent in groups: :func:`groups`). ``worker_memory``:
    bytes one worker may use (default: available memory / ``workers``).
    """
    tasks = sweep.tasks()
    per_task = sweep.chunk()
    nt = len(sweep.times)
    n_max = max(sweep.layers)
    n_obs = len(sweep.observables) + 4  # observables and the per-member scalars
    task_bytes = per_task * (8 * nt * (n_obs + (n_max if sweep.velocity else 0))
                             + 8 * n_max) + BYTES_PER_LAYER * (n_max + 1)
    members_total = sweep.members * sweep.n_points
    out_bytes = members_total * 8 * nt * (n_obs + (n_max if sweep.velocity else 0))
    out = {"points": sweep.n_points, "tasks": len(tasks), "members_per_task": per_task,
           "task_bytes": task_bytes, "output_bytes": out_bytes,
           "worker_memory": worker_memory or available_memory() / max(workers, 1),
           "events_per_layer": np.nan, "seconds_per_event": np.nan, "seconds_per_task": np.nan,
           "seconds_per_member": np.nan, "event_cost_exponent": 0.0, "load_seconds": np.nan,
           "combine_seconds": np.nan, "seconds": np.nan, "wall_seconds": np.nan,
           "workers": workers}
    if calibrate:
        try:
            out.update(_calibrate(sweep, tasks, workers, out_bytes))
        except RunError:  # a calibration member itself ran out of its budget: no estimate
            pass
    return out


#: bytes per second assumed for the output's write (zlib level 4) in the plan
WRITE_RATE = 100e6


def _calibrate(sweep, tasks, workers, plan_bytes):
    """The cost model of :func:`plan`, measured here (``plan_bytes``: the output's)."""
    import time

    layers = np.asarray(sweep.layers, dtype=float)

    def scene_at(p, n):
        if n < sweep.layers[p]:
            return _calibration_scene(sweep, p, n) or sweep.scene(p)
        return sweep.scene(p)

    with tempfile.TemporaryDirectory() as tmp, journal.Journal(Path(tmp) / journal.NAME) as book:
        def timed(scene, members, repeat=1):
            """Best seconds of a task of ``members`` on ``scene`` (its run and its journal
            record), its events per member and its arrays."""
            best = np.inf
            for _ in range(repeat):
                t0 = time.perf_counter()
                arrays = task_arrays(sweep, scene, (0, 0, members))
                book.append(_header(sweep, (0, 0, members), "done"), arrays)
                best = min(best, time.perf_counter() - t0)
            return best, float(arrays["event_count"].sum()) / members, arrays

        p_small, p_big = int(np.argmin(layers)), int(np.argmax(layers))
        small = scene_at(p_small, 2000)
        t0 = time.perf_counter()
        timed(small, 1)  # the kernels compiled or loaded
        load = time.perf_counter() - t0
        one, e_small, arrays = timed(small, 1, repeat=3)
        four, _, _ = timed(small, 4, repeat=3)
        # the output's write: a one-member dataset's fixed cost (the first write in this
        # process is paid while the tasks run), then the bytes at an assumed 100 MB/s
        warm_writer()
        t0 = time.perf_counter()
        store.write_netcdf(xr.Dataset({name: xr.Variable(store.MEMBER_DIMS[:a.ndim], a)
                                       for name, a in arrays.items() if name != "member"}),
                           Path(tmp) / "out.nc")
        write = time.perf_counter() - t0
        member = max((four - one) / 3, 0.0)  # a member's own cost at the small point
        fixed = max(one - member, 0.0)

        def event_cost(n):
            big = scene_at(p_big, n)
            sec, e, _ = timed(big, 1, repeat=2 if n <= 20_000 else 1)
            extra = e - e_small
            # far more events than the small point: the difference of the two; small
            # scenes, where timing noise can make that difference vanish: the whole time
            for cost in ((sec - one) / extra if extra > 0.5 * e else 0.0,
                         (sec - fixed) / max(e, 1.0), sec / max(e, 1.0)):
                if cost > 0:
                    break
            return cost, e / big.layers, big.layers

        b1, per_layer, n1 = event_cost(min(sweep.layers[p_big], 20_000))
        exponent = 0.0
        if sweep.layers[p_big] > n1:
            b2, per_layer, n2 = event_cost(min(sweep.layers[p_big], 200_000))
            if n2 > n1 and b1 > 0 and b2 > 0:
                exponent = float(np.clip(np.log(b2 / b1) / np.log(n2 / n1), 0.0, 0.5))
            b1, n1 = b2, n2
    member_cost = sweep.members * float(np.sum(
        member + layers * per_layer * b1 * (layers / n1) ** exponent))
    seconds = member_cost + len(tasks) * fixed
    combine = write + plan_bytes / WRITE_RATE
    from ..solvers import SOLVERS, WORK_COUNTERS

    unit = WORK_COUNTERS[SOLVERS[sweep.scene(p_big).solver].WORK]  # what the solver counts
    return {"events_per_layer": per_layer, "seconds_per_event": b1, "work_unit": unit,
            "event_cost_exponent": exponent, "seconds_per_task": fixed,
            "seconds_per_member": member, "load_seconds": load, "combine_seconds": combine,
            "seconds": seconds, "wall_seconds": load + seconds / max(workers, 1) + combine}


def format_plan(pl):
    """The plan in one line."""
    mib = 2.0**20
    unit = pl.get("work_unit", "events")
    line = (f"plan: {pl['points']} point(s), {pl['tasks']} task(s) of up to "
            f"{pl['members_per_task']} member(s), about {pl['task_bytes'] / mib:.3g} MiB per "
            f"task, output about {pl['output_bytes'] / mib:.3g} MiB before compression")
    if np.isfinite(pl["seconds"]):
        line += (f", about {_duration(pl['wall_seconds'])} on {pl['workers']} worker(s) "
                 f"({pl['seconds']:.3g} s of compute, {pl['combine_seconds']:.2g} s to "
                 f"write the output; calibrated here: {pl['events_per_layer']:.3g} {unit} "
                 f"per layer, "
                 f"{1e9 * pl['seconds_per_event']:.3g} ns per {unit.split()[-1].rstrip('s')}, "
                 f"{1e3 * pl['seconds_per_task']:.2g} ms per task)")
    return line


def _duration(seconds):
    """``seconds`` for a person: s, min or h."""
    if seconds < 120:
        return f"{seconds:.2g} s"
    if seconds < 7200:
        return f"{seconds / 60:.3g} min"
    return f"{seconds / 3600:.3g} h"


def check_plan(pl, folder, force=False):
    """Refuse (InputError, unless ``force``) a task larger than a worker's memory, or an
    output larger than the free space of its folder."""
    import shutil

    if force:
        return
    if pl["task_bytes"] > pl["worker_memory"]:
        raise InputError("sweep.members_per_task", f"a task needs about "
                         f"{pl['task_bytes'] / 2**30:.3g} GiB, more than a worker's "
                         f"{pl['worker_memory'] / 2**30:.3g} GiB: set fewer members per task "
                         "or keep no velocity (--force to run anyway)")
    free = shutil.disk_usage(folder).free
    if 2 * pl["output_bytes"] > free:  # the parts and the combined output
        raise InputError("-o", f"the parts and the output need up to "
                         f"{2 * pl['output_bytes'] / 2**30:.3g} GiB before compression; "
                         f"{free / 2**30:.3g} GiB is free in {folder} (--force to run anyway)")
