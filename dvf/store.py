"""Datasets: building the ``dvf run`` dataset, provenance, atomic netCDF writes.

The variable names, units and attributes are described in ``docs/formats.md``;
every dataset follows CF-1.10 (tested with the IOOS compliance checker). Every
dataset says how it was made: the dvf version,
the command (``history``), the scene as run (JSON, with its SHA-256), the
solver and its options, and the seed and member index of the initial profile.
"""

import datetime
import functools
import hashlib
import importlib
import json
import os
import socket
import tempfile
import threading
from pathlib import Path

import numpy as np
import xarray as xr

from ._version import __version__
from .errors import InputError
from .observables import BY_NAME, SCHEMA
from .scene import MUI_RANGE

CONVENTIONS = "CF-1.10"

#: the netCDF-C / HDF5 libraries are not thread-safe: one file operation at a time per process
NETCDF_LOCK = threading.Lock()
SOURCE = f"dvf {__version__}: exact simulation of da Vinci fluids (layered Coulomb friction)"

#: the longest ``long_name`` any dataset carries: it labels plot axes (xarray writes
#: "long_name [units]"), so the explanation goes into ``comment``
LONG_NAME_MAX = 40

VELOCITY_ATTRS = ("layer velocity", "m s-1", "velocity of the layer along the flow")
PACKING_ATTRS = ("interface solid fraction", "1", "phi: the packing of the grains that "
                 "shear at the interface (friction raised by K (phi - phi_eq)); phi_0 where "
                 "an interface has no friction")

#: per-run scalars of an ensemble: name -> (long_name, units, comment)
SCALAR_ATTRS = {
    "convergence_time": ("convergence time", "s",
                         "first time the stack is one cluster; NaN: not one cluster by t_end"),
    # the solver's work counter (BatchResult.work_count) under one name
    "event_count": ("work count of the run", "1", "the solver's work counter: events, "
                    "steps or right-hand-side evaluations, by the solver that ran it"),
    "ambiguous_onsets": ("ambiguous onsets", "1",
                         "onset resolutions with more than one overloaded interface"),
    "wall_time": ("wall-clock time of the run", "s", "wall-clock time of the member's run, "
                  "kernel loading left out (where one solver call runs several members, "
                  "each gets the share of its events)"),
}


#: what a result beyond MUI_RANGE means
MUI_BEYOND = (f"beyond the I <= {MUI_RANGE:g} that mu(I) was fitted on (Jop, Forterre and "
              "Pouliquen 2006): the friction law is extrapolated there")


def inertial_number_warning(largest, number=True):
    """The note a mu(I) result carries where its largest inertial number ``largest`` is
    beyond :data:`MUI_RANGE` ('' where it is within); without ``number`` the note leaves
    the figure out (it stands beside it)."""
    if not largest > MUI_RANGE:
        return ""
    return (f"the inertial number reached {largest:.3g}, " if number else
            "the largest inertial number is ") + MUI_BEYOND


def attrs(long_name, units=None, comment=None, **extra):
    """CF attributes of a variable: a short ``long_name`` (at most :data:`LONG_NAME_MAX`
    characters), ``units`` (left out for strings and flags), the explanation in ``comment``."""
    if len(long_name) > LONG_NAME_MAX:
        raise ValueError(f"long_name {long_name!r} is longer than {LONG_NAME_MAX} characters")
    out = {"long_name": long_name}
    if units is not None:
        out["units"] = units
    if comment:
        out["comment"] = comment
    return {**out, **extra}


def _var(dims, data, long_name, units=None, comment=None, **extra):
    return xr.Variable(dims, data, attrs(long_name, units, comment, **extra))


#: the name of the output-time dimension and coordinate. It is elapsed simulated time
#: in seconds, which names no calendar: CF's time coordinate (``standard_name =
#: "time"``, and a dimension named ``time``, which checkers take for one) needs a
#: reference date, so it is ``t``, with no ``standard_name`` or ``axis``
TIME = "t"


def load_dataset_modules():
    """Import what making a dataset imports at its first variable: xarray loads
    ``dask.array`` then (about a quarter of a second), and a run imports it before its
    progress bar starts, so that the bar ends when the work does."""
    importlib.import_module("dask.array")


def time_coord(times):
    """The ``t`` coordinate (:data:`TIME`): elapsed simulated time in seconds."""
    return _var(TIME, np.asarray(times, dtype=float), "time since the start", "s",
                "simulated time elapsed since the initial profile (not a calendar time)")


def dim_name(key):
    """The dataset name of the scene key ``key`` swept by a grid: a valid identifier
    (``profile.kind`` -> ``profile_kind``); the key itself is kept in the ``dvf_key``
    attribute of its coordinate."""
    return key.replace(".", "_")


def ensemble_arrays(result, members, observables=None):
    """The per-member arrays of a batch result, as an ensemble dataset stores them:
    ``member``, the count observables ``(member, t)`` (``observables``: a subset of the
    names of :data:`dvf.observables.SCHEMA`, default all), the per-run scalars
    ``(member)`` (:data:`SCALAR_ATTRS`, and the solver's ``extras`` where the result has
    them) and, if the result kept them, ``velocity`` ``(member, t, layer)``."""
    names = [o.name for o in SCHEMA] if observables is None else list(observables)
    out = {"member": np.asarray(members, dtype=np.int32)}
    out.update((name, result.observables[name]) for name in names)
    out.update((name, _scalar(result, name)) for name in SCALAR_ATTRS)
    out.update(result.extras)
    if result.velocity is not None:
        out["velocity"] = result.velocity
    if result.packing is not None:
        out["packing"] = result.packing
    return out


def member_attrs(name):
    """The attributes of the per-member variable ``name`` of an ensemble dataset."""
    if name in BY_NAME:
        return attrs(*BY_NAME[name].meta)
    if name == "velocity":
        return attrs(*VELOCITY_ATTRS)
    if name == "packing":
        return attrs(*PACKING_ATTRS)
    if name in SCALAR_ATTRS:
        return attrs(*SCALAR_ATTRS[name])
    from .solvers import extras

    return attrs(*extras()[name])


def member_coord(members):
    """The ``member`` coordinate: member indices ``k`` of the profile stream."""
    return _var("member", np.asarray(members, dtype=np.int32), "ensemble member", "1",
                "member index k of the initial profile stream", standard_name="realization")


#: the dimensions of a per-member variable, by its number of axes: scalars (member),
#: count observables (member, t), velocity (member, t, layer); a sweep puts its grid first
MEMBER_DIMS = ("member", TIME, "layer")


def friction_variables(scene):
    """The friction coefficients of ``scene`` beyond ``mu_s``, per interface: ``mu_d`` for
    constant friction, ``mu_2`` and ``i_0`` for mu(I) (``mu_d`` is not used there)."""
    if scene.friction == "constant":
        return {"mu_d": _var("interface", scene.mu_d, "dynamic friction coefficient", "1")}
    return {"mu_2": _var("interface", scene.mu_2, "friction coefficient as I -> inf", "1",
                         "mu(I) = mu_s + (mu_2 - mu_s) / (1 + i_0 / I), the limit at large "
                         "inertial number I"),
            "i_0": _var("interface", scene.i_0, "inertial number of the midpoint", "1",
                        "i_0 of mu(I): where mu is half-way from mu_s to mu_2"),
            "grain_size": _var((), scene.grain_size, "grain size", "m", "the grain diameter "
                               "d_g of the inertial number I = (|dv| / d) d_g / sqrt(P / "
                               "rho_g)"),
            "solid_fraction": _var((), scene.solid_fraction, "solid fraction", "1",
                                   "phi: the grains' density is the layer density over phi")}


def packing_variables(scene):
    """The packing law of ``scene`` (``[packing]``), or nothing for a scene without one."""
    p = scene.packing
    if p is None:
        return {}
    out = {"phi_0": _var("interface", p.phi_0, "initial solid fraction", "1",
                         "phi at t = 0 per interface"),
           "phi_c": _var((), p.phi_c, "critical solid fraction", "1",
                         "phi_c: the packing a slipping interface relaxes to (phi_eq = phi_c"
                         + (" - a I)" if scene.friction == "mu_of_i" else ")")),
           "dilatancy": _var((), p.dilatancy, "dilatancy constant", "1",
                             "K: d phi / dt = -phi gamma K (phi - phi_eq), friction raised "
                             "by K (phi - phi_eq)")}
    if scene.friction == "mu_of_i":
        out["phi_eq_slope"] = _var((), p.a, "slope of phi_eq in I", "1",
                                   "a of phi_eq = phi_c - a I ([packing] a)")
    return out


def _extra_attrs(result, row):
    """The solver's own per-run results (its ``extras``) of row ``row`` as global
    attributes of a run dataset, with :func:`inertial_number_warning` where it applies."""
    out = {name: (int(a[row]) if np.issubdtype(a.dtype, np.integer) else float(a[row]))
           for name, a in result.extras.items()}
    warning = inertial_number_warning(out["max_inertial_number"]) \
        if "max_inertial_number" in out else ""
    return {**out, "inertial_number_warning": warning} if warning else out


def _scalar(result, name):
    """Per-member scalar ``name`` of :data:`SCALAR_ATTRS` from a solver result."""
    return result.work_count if name == "event_count" else getattr(result, name)


def layer_coord(n):
    """The ``layer`` coordinate, 1 .. ``n`` from plate A."""
    return _var("layer", np.arange(1, n + 1, dtype=np.int32), "layer", "1",
                "layer index from plate A (1) to plate B (N)")


def history_line(step):
    """One line of a ``history`` attribute, as CF and NCO keep it: an ISO 8601 UTC
    timestamp, then the step (the command or call that made or changed the file)."""
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{now}: {step}"


def append_history(previous, line):
    """``previous`` history with ``line`` (from :func:`history_line`) appended, newest last."""
    return f"{previous.rstrip()}\n{line}" if previous and previous.strip() else line


def run_dataset(scene, result, row=0, member=0, seed=None, history=""):
    """The ``dvf run`` dataset of row ``row`` of a solver result.

    Parameters
    ----------
    scene : dvf.Scene
    result : dvf.solvers.base.BatchResult
        Result of a batch of members.
    row : int
        Row of ``result`` (a batch may hold several members).
    member : int
        Member index of the initial profile stream (recorded as provenance).
    seed : int or None
        Master seed of the profile (recorded as provenance).
    history : str
        The command that made the dataset.
    """
    n = scene.layers
    times = result.times
    coords = {
        TIME: time_coord(times),
        "layer": layer_coord(n),
        "interface": _var("interface", np.arange(0, n + 1, dtype=np.int32), "interface", "1",
                          "interface index: interface j lies between layers j and j+1 "
                          "(0 touches plate A, N plate B)"),
    }
    # a channel's layers are per unit area of plate, a pipe's shells per unit length
    pipe = scene.geometry == "pipe"
    per, mass_units, force_units = (("unit length", "kg m-1", "N m-1") if pipe else
                                    ("unit area", "kg m-2", "Pa"))
    data = {
        "mass": _var("layer", scene.mass, f"layer mass per {per}", mass_units,
                     "shell i (1-based): rho pi d^2 (2i - 1)" if pipe else None),
        "body_force": _var("layer", scene.body_force, f"body force per {per}", force_units,
                           f"body force per {per} along the flow, m g cos(tilt)"),
        "pressure": _var("interface", scene.pressure, "normal pressure", "Pa",
                         "normal pressure at the interface"),
        "mu_s": _var("interface", scene.mu_s, "static friction coefficient", "1"),
        "initial_velocity": _var("layer", result.initial_velocity[row], "initial velocity",
                                 "m s-1", "velocity of the layer along the flow at time 0"),
    }
    data.update(friction_variables(scene))
    data.update(packing_variables(scene))
    if pipe:
        data["interface_area"] = _var("interface", scene.area, "interface area per unit length",
                                      "m", "the cylinder between shells j and j+1: 2 pi j d "
                                      "(0 on the axis)")
    if result.velocity is not None:
        data["velocity"] = _var((TIME, "layer"), result.velocity[row], *VELOCITY_ATTRS)
    if result.packing is not None:
        data["packing"] = _var((TIME, "interface"), result.packing[row], *PACKING_ATTRS)
    if result.interface_force is not None:
        data["interface_force"] = _var(
            (TIME, "interface"), result.interface_force[row],
            "interface force per unit length" if pipe else "interface shear stress",
            force_units, f"tangential force per {per} that the B side of the interface "
            "exerts on its A side")
    for obs in SCHEMA:
        data[obs.name] = _var(TIME, result.observables[obs.name][row].astype(obs.dtype),
                              *obs.meta)
    if result.events:
        sel = result.events["member"] == row
        kinds = np.asarray(result.event_kinds, dtype="U7")
        count = int(np.count_nonzero(sel))
        coords["event"] = _var("event", np.arange(count, dtype=np.int32), "event number", "1",
                               "events in the order they happened, from 0")
        data["event_time"] = _var("event", result.events["time"][sel], "event time", "s",
                                  "time of the event (the state after it is the output at "
                                  "that time)")
        data["event_kind"] = _var("event", kinds[result.events["kind"][sel]], "event kind",
                                  comment="merge, cross, split, stick or release")
        data["event_interface"] = _var("event", result.events["interface"][sel].astype(np.int32),
                                       "event interface", "1",
                                       "index of the interface where the event happened")
    attrs = {
        "title": "da Vinci fluid run",
        "Conventions": CONVENTIONS,
        "source": SOURCE,
        "history": history,
        "dvf_version": __version__,
        "dvf_code_sha256": code_digest(),
        "solver": scene.solver,
        "solver_options": json.dumps(scene.solver_options or {}, sort_keys=True),
        "convergence_time": float(result.convergence_time[row]),
        "convergence_time_units": "s",
        "ambiguous_onsets": int(result.ambiguous_onsets[row]),
        "event_count": int(result.work_count[row]),
        **result.settings,
        "onset": scene.onset,
        "friction_law": scene.friction,
        "geometry": scene.geometry,
        **_extra_attrs(result, row),
        "member": int(member),
        "seed": -1 if seed is None else int(seed),
        "scene": scene.to_json(),
        "scene_sha256": scene.digest(),
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


#: the code that computes what a sweep stores (paths below the package): a change here
#: refuses the resume of a sweep; reports, fits, benchmarks and the CLI are left out
RESULT_CODE = ("__init__.py", "validators.py", "api.py", "errors.py", "jit.py",
               "observables.py", "overrides.py", "packing.py", "profiles.py", "registry.py",
               "scene.py", "store.py", "solvers", "study/spec.py", "study/sweep.py",
               "study/combine.py", "study/journal.py")


def result_code_files():
    """The ``.py`` files of :data:`RESULT_CODE`, sorted."""
    root = Path(__file__).parent
    files = set()
    for entry in RESULT_CODE:
        path = root / entry
        files |= set(path.rglob("*.py")) if path.is_dir() else {path}
    return sorted(files)


@functools.lru_cache(maxsize=1)
def code_digest():
    """SHA-256 of the source that computes results (:func:`result_code_files`, path and
    bytes): two builds that compute differently have different digests."""
    root = Path(__file__).parent
    h = hashlib.sha256()
    for path in result_code_files():
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: the filter of every numeric variable dvf writes (``scripts/bench_write.py`` compares
#: the filters netCDF4 ships, side by side)
COMPRESSION = dict(zlib=True, complevel=4)


def write_netcdf(ds, path, checksum=False, compression=None):
    """Write ``ds`` to ``path`` atomically: a temporary file in the same folder, then rename.

    A reader never sees a partial file; an interrupted write leaves no ``path``
    (only a ``.NAME.*.part`` file, which the next sweep on that output removes).
    Numeric variables are compressed (:data:`COMPRESSION`, or ``compression``: netCDF4
    encoding keys); with ``checksum`` each of
    their chunks also carries HDF5's Fletcher-32 checksum, which every read
    verifies. Dask-backed variables are computed block by block with the
    synchronous scheduler. As CF asks, coordinate variables have no
    ``_FillValue``, and string coordinates (a swept ``profile_kind``) are stored
    as character arrays (xarray reads them back as strings). Encodings already
    set on a variable (integers stored with a fill value) are kept.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    encoding = {}
    for name, var in ds.variables.items():
        enc = {k: v for k, v in var.encoding.items() if k in ("dtype", "_FillValue")}
        if var.dtype.kind in "fiub" and var.ndim > 0:
            enc.update(COMPRESSION if compression is None else compression,
                       fletcher32=bool(checksum))
        if name in ds.dims:
            if var.dtype.kind in "fiub":
                enc["_FillValue"] = None
            elif var.dtype.kind in "UOS":
                enc["dtype"] = "S1"
        if enc:
            encoding[name] = enc
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=folder)
    os.close(fd)
    import dask

    try:
        # dask's synchronous scheduler for the write: in a process with a distributed
        # client (a sweep's, or a worker's own) xarray would otherwise take a
        # distributed lock for every variable, a round trip to the scheduler each
        # (measured: 0.1 s for a part that writes in 0.015 s); lazily loaded velocity
        # blocks of the combine are computed here, one after the other
        with NETCDF_LOCK, dask.config.set(scheduler="synchronous"):
            ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


class OutputLock:
    """One writer per output: the lock file ``OUT.lock``, held with ``flock``.

    A writer opens (or creates) the lock file and takes an exclusive ``flock`` on it,
    which the kernel holds for exactly as long as the process lives (a kill -9
    included): only one process can hold it, so no check-then-act race can give two
    holders. Holding it, the writer checks that the path still names the file it
    locked (a releasing holder unlinks it), and records its host, process id and
    start time there. A second writer is refused (:class:`~dvf.errors.InputError`
    naming the holder). A lock file whose ``flock`` is free is taken over (``echo``
    says so) only when what it records shows its holder gone: empty (a writer killed
    before it wrote), or a process of this host that no longer exists. It is refused
    when unreadable (not a lock dvf wrote), when it names a live process (a writer
    that does not ``flock``), or another host (which cannot be checked from here):
    remove it by hand once that run is known to be gone. Use as a context manager.
    """

    def __init__(self, output, echo=None):
        self.output = Path(output)
        self.path = Path(str(output) + ".lock")
        self.echo = echo
        self.held = False
        self._fd = None

    def _holder(self):
        try:
            holder = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return None
        return holder if isinstance(holder, dict) else None

    def _refuse(self, problem):
        raise InputError(str(self.output), problem)

    def _busy(self):
        holder = self._holder()
        who = (f"pid {holder.get('pid')} on host {holder.get('host')} since "
               f"{holder.get('started')}" if holder else "another process")
        self._refuse(f"is being written by {who} (lock file {self.path}); one output has "
                     "one writer at a time")

    def _recorded(self, fd):
        """Why the lock file ``fd`` (its ``flock`` held) may not be taken over, or None;
        and the holder it records, for the message."""
        os.lseek(fd, 0, os.SEEK_SET)
        raw = b""
        while len(raw) < 65536:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            raw += chunk
        if not raw.strip():
            return None, None
        try:
            holder = json.loads(raw)
        except ValueError:
            holder = None
        pid = holder.get("pid") if isinstance(holder, dict) else None
        if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
            return (f"has a lock file {self.path} that dvf cannot read: if no dvf writes "
                    f"{self.output}, remove it"), None
        if holder.get("host") != socket.gethostname():
            return (f"is locked by pid {pid} on host {holder.get('host')} (lock file "
                    f"{self.path}), which cannot be checked from here: once that run is "
                    "known to be gone, remove the lock file"), holder
        if _alive(pid) and pid != os.getpid():
            return (f"is being written by pid {pid} on host {holder.get('host')} since "
                    f"{holder.get('started')} (lock file {self.path}); one output has one "
                    "writer at a time"), holder
        return None, holder

    def acquire(self):
        import fcntl

        me = {"host": socket.gethostname(), "pid": os.getpid(),
              "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
        if self.path.is_symlink() or (self.path.exists() and not self.path.is_file()):
            self._refuse(f"has a lock path {self.path} that is not a regular file: move it "
                         "away")
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            except OSError as err:
                self._refuse(f"cannot open its lock file {self.path} ({err.strerror})")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                self._busy()
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # released and unlinked between our open and our flock
                os.close(fd)
                continue
            problem, holder = self._recorded(fd)
            if problem:
                os.close(fd)
                self._refuse(problem)
            if holder is not None and self.echo is not None:
                self.echo(f"dvf: taking over the stale lock {self.path} (pid "
                          f"{holder.get('pid')} on {holder.get('host')}, gone)")
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, json.dumps(me).encode())
            os.fsync(fd)
            self._fd = fd
            self.held = True
            return self
        self._refuse(f"could not take the lock {self.path}")

    def release(self):
        if self.held:
            try:  # unlinked while the flock is held: a waiting opener then retries
                if os.fstat(self._fd).st_ino == os.stat(self.path).st_ino:
                    self.path.unlink()
            except FileNotFoundError:
                pass
            os.close(self._fd)
            self._fd = None
            self.held = False

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
