"""Scenes: the parameters of one da Vinci fluid run, validated, with derived arrays.

A scene is the TOML table described in ``docs/formats.md`` (keys below). Build one
with :func:`load_scene` (a file), :meth:`Scene.from_dict` (a mapping) or
``Scene.from_dict({...})`` in Python; every problem is reported as an
:class:`~dvf.errors.InputError` naming the key, before anything runs.

Derived quantities (docs/model.md), interfaces ``j = 0..N``:

* ``mass[i] = density_i * width`` (per unit area; a pipe's below), ``body_force =
  mass*g*cos(tilt)``;
* ``pressure[j] = P + sum_{k<=j} mass[k]*g*sin(tilt)`` (tilt loads towards plate B);
* ``mu_s[j]``, ``mu_d[j]``: the given scalars or lists, zero at a smooth plate;
* ``area[j]``: the area of interface ``j`` per unit area (a channel: 1), or in a pipe
  (``geometry = "pipe"``: coaxial shells, layer 1 the central rod) per unit length,
  ``2 pi j d``, with ``mass[i] = density_i pi d^2 (2i - 1)`` (1-based ``i``); the friction
  capacities are ``mu P area`` (:attr:`Scene.static_capacity` and the others).
"""

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import packing as packing_law
from . import validators, profiles
from .errors import InputError
from .solvers import SOLVERS

SCENE_KEYS = ("layers", "width", "density", "gravity", "pressure", "mu_d", "mu_s", "tilt",
              "plate_a", "plate_b", "onset", "profile", "run", "friction", "geometry",
              "packing")
#: ``geometry``: parallel layers between two plates, or coaxial shells in a pipe (plate A
#: is then the axis, plate B the wall)
GEOMETRIES = ("channel", "pipe")
#: friction laws (``[friction] law``): constant coefficients mu_d and mu_s, or the
#: rate-dependent mu(I) = mu_s + (mu_2 - mu_s) / (1 + i_0 / I) of the inertial number
LAWS = ("constant", "mu_of_i")
#: the inertial numbers the mu(I) law was fitted on reach about this (Jop, Forterre and
#: Pouliquen 2006): a run beyond it says so beside its results
MUI_RANGE = 0.5
FRICTION_KEYS = {"constant": ("law",),
                 "mu_of_i": ("law", "mu_2", "i_0", "grain_size", "solid_fraction")}
#: the largest i_0 of mu(I) (measured: steps solve to 1e7, not at 1e8)
MAX_I0 = 1e7
PLATES = ("rough", "smooth")
ONSETS = ("ratio", "shallowest")
SPACINGS = ("linear", "log")
#: [run] keys of every solver; each solver adds its own (its ``OPTIONS``)
RUN_KEYS = ("solver", "t_end", "times", "samples", "spacing", "t_first")
DEFAULT_SAMPLES = 61


def _friction(value, key, n, plates):
    """Per-interface array (N+1) from a scalar or a list; zero at smooth plates."""
    if isinstance(value, (list, tuple)):
        arr = np.array(validators.real_list(value, key, length=n + 1, minimum=0.0))
        for j, smooth in ((0, plates[0] == "smooth"), (n, plates[1] == "smooth")):
            if smooth and arr[j] != 0.0:
                plate = "plate_a" if j == 0 else "plate_b"
                raise InputError(f"{key}[{j}]", f"{plate} is smooth, so interface {j} has no "
                                 "friction: set it to 0 or make the plate rough")
        return arr
    arr = np.full(n + 1, validators.real(value, key, minimum=0.0))
    if plates[0] == "smooth":
        arr[0] = 0.0
    if plates[1] == "smooth":
        arr[n] = 0.0
    return arr


def _times(run, prefix="run"):
    """Output times from the [run] table (validated)."""
    if "times" in run:
        for other in ("samples", "spacing", "t_first"):
            if other in run:
                raise InputError(f"{prefix}.{other}", "not used when run.times is given")
        times = np.array(validators.real_list(run["times"], f"{prefix}.times", minimum=0.0))
        if times.size == 0:
            raise InputError(f"{prefix}.times", "must not be empty")
        if np.any(np.diff(times) <= 0):
            raise InputError(f"{prefix}.times", "must be strictly increasing")
        t_end = times[-1]
        if "t_end" in run:
            t_end = validators.real(run["t_end"], f"{prefix}.t_end", minimum=0.0)
            if times[-1] > t_end:
                raise InputError(f"{prefix}.times", f"last time {times[-1]} exceeds t_end {t_end}")
        return times, t_end
    if "t_end" not in run:
        raise InputError(f"{prefix}.t_end", "required (or give run.times)")
    t_end = validators.real(run["t_end"], f"{prefix}.t_end", positive=True)
    samples = validators.integer(run.get("samples", DEFAULT_SAMPLES), f"{prefix}.samples", minimum=1)
    if samples > MAX_SAMPLES:
        raise InputError(f"{prefix}.samples", f"{samples} output times is more than "
                         f"{MAX_SAMPLES}: every observable is kept at every one")
    spacing = validators.choice(run.get("spacing", "linear"), f"{prefix}.spacing", SPACINGS)
    if spacing == "linear":
        if "t_first" in run:
            raise InputError(f"{prefix}.t_first", "only used with spacing = \"log\"")
        return _distinct(np.linspace(0.0, t_end, samples), prefix), t_end
    if "t_first" not in run and not t_end * 1e-3 > 0:
        raise InputError(f"{prefix}.t_end", f"t_end = {t_end:g} s is too small for log "
                         "spacing (its default t_first, t_end / 1000, is 0)")
    t_first = validators.real(run.get("t_first", t_end * 1e-3), f"{prefix}.t_first", positive=True)
    if t_first > t_end:
        raise InputError(f"{prefix}.t_first", f"must be <= t_end ({t_end}), got {t_first}")
    if samples == 1:
        return np.array([t_end]), t_end
    times = np.geomspace(t_first, t_end, samples)
    times[-1] = t_end
    return _distinct(times, prefix), t_end


def _distinct(times, prefix):
    """``times``, refused where rounding makes two of them one (a ``t_end`` or
    ``t_first`` near the smallest float)."""
    if np.any(np.diff(times) <= 0):
        raise InputError(f"{prefix}.t_end", f"t_end = {times[-1]:g} s is too small for "
                         f"{times.size} distinct output times")
    return times


#: most layers: the kernels index interfaces 0..N with 32-bit integers
MAX_LAYERS = 2**31 - 2
#: most output times of a run (each observable is kept at each)
MAX_SAMPLES = 10_000_000
#: bytes per layer that a scene and a solver's state need at the least (derived arrays
#: of the scene, the exact solver's 80-90 B of state and its inputs)
BYTES_PER_LAYER = 200


def available_memory():
    """Bytes of memory available to this process now (psutil, which dask brings)."""
    import psutil

    return psutil.virtual_memory().available


def require_memory(need, key, what, hint=""):
    """Refuse (InputError naming ``key``) ``need`` bytes for ``what`` if this machine has
    not that much memory available; below 1 GiB nothing is asked of the system."""
    if need < 2**30:
        return
    have = available_memory()
    if need > have:
        raise InputError(key, f"{what} need about {need / 2**30:.3g} GiB; "
                         f"{have / 2**30:.3g} GiB is available{hint}")


#: largest speed (m/s) a run may reach: far inside float64, so that gaps and times of
#: events keep their meaning
MAX_SPEED = 1e150


def _check_magnitudes(mass, gravity, pressure, mu_s, t_end, mu_key="mu_s"):
    """Refuse scenes whose derived quantities overflow float64, or whose accelerations
    over ``t_end`` could carry velocities beyond :data:`MAX_SPEED` (``mu_s``: the largest
    coefficient per interface, times the interface's area; ``mu_key`` its key)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if not np.all(np.isfinite(mass)):
            raise InputError("width", "density x width overflows float64")
        if not mass.min() > 0:
            raise InputError("density", f"density x width underflows to {mass.min():g} "
                             "kg/m2: a layer must have a mass")
        if not np.all(np.isfinite(pressure)):
            raise InputError("pressure", "the pressure (with the tilt's load) overflows float64")
        force = mu_s * pressure
        if not np.all(np.isfinite(force)):
            raise InputError(mu_key, f"{mu_key} x pressure overflows float64")
        if not np.isfinite(2.0 * force.max() / mass.min()):
            raise InputError("density", f"density x width = {mass.min():.3g} kg/m2 is too "
                             "small: the friction's accelerations overflow float64")
        acc = abs(gravity) + 2.0 * force.max() / mass.min()
        if not np.isfinite(acc) or acc * t_end > MAX_SPEED:
            raise InputError("run.t_end", f"accelerations up to {acc:.3g} m/s2 over t_end = "
                             f"{t_end:.3g} s could reach speeds beyond {MAX_SPEED:g} m/s")


def _law(d):
    """The friction law of a scene mapping (``[friction] law``, default constant)."""
    table = d.get("friction", {"law": "constant"})
    validators.table(table, "friction")
    law = validators.choice(table.get("law", "constant"), "friction.law", LAWS)
    for key in ("grain_size", "solid_fraction"):
        if law == "constant" and key in table:
            raise InputError(f"friction.{key}", 'only used with law = "mu_of_i" (it sets the '
                             "inertial number I); constant friction has no I")
    validators.no_unknown(table, FRICTION_KEYS[law], "friction", f' for law "{law}"')
    return law


def _rate_law(table, n, plates, mu_s):
    """``mu_2`` and ``i_0`` per interface of a mu(I) scene, validated against ``mu_s``."""
    for key in ("mu_2", "i_0"):
        if key not in table:
            raise InputError(f"friction.{key}", 'required with law = "mu_of_i"')
    mu_2 = _friction(table["mu_2"], "friction.mu_2", n, plates)
    listed = isinstance(table["mu_2"], (list, tuple))
    bad = np.nonzero(mu_2 < mu_s)[0]
    if bad.size:
        j = int(bad[0])
        raise InputError(f"friction.mu_2[{j}]" if listed else "friction.mu_2",
                         f"mu_2 = {mu_2[j]} is below mu_s = {mu_s[j]} at interface {j}: mu(I) "
                         "must rise from mu_s to mu_2")
    rough = mu_s > 0.0
    equal = (mu_2 == mu_s) & rough
    if equal.any() and not equal[rough].all():
        j = int(np.nonzero(equal)[0][0])
        raise InputError(f"friction.mu_2[{j}]" if listed else "friction.mu_2",
                         f"mu_2 = mu_s at interface {j} but not at every interface: give "
                         "mu_2 > mu_s everywhere, or mu_2 = mu_s everywhere (constant friction)")
    if isinstance(table["i_0"], (list, tuple)):
        i_0 = np.array(validators.real_list(table["i_0"], "friction.i_0", length=n + 1,
                                            positive=True))
    else:
        i_0 = np.full(n + 1, validators.real(table["i_0"], "friction.i_0", positive=True))
    if i_0.max() > MAX_I0:
        j = int(np.argmax(i_0))
        raise InputError(f"friction.i_0[{j}]" if isinstance(table["i_0"], (list, tuple))
                         else "friction.i_0", f"i_0 = {i_0[j]:g} is above {MAX_I0:g}: the slip "
                         "law is then too steep for a float64 step (mu(I) is mu_s to within "
                         "1/i_0 anyway: use law = \"constant\" with mu_d = mu_s)")
    return mu_2, i_0


def _grain_scale(table, width, n):
    """``grain_size`` (m, default the layer width) and ``solid_fraction`` (default 1) of a
    mu(I) scene's ``[friction]`` table, validated."""
    grain = width
    if "grain_size" in table:
        grain = validators.real(table["grain_size"], "friction.grain_size", positive=True)
        if grain > width * n:
            raise InputError("friction.grain_size", f"{grain:g} m is larger than the whole "
                             f"stack ({n} layers of {width:g} m): a layer is many grains, "
                             "and the stack at least one")
    phi = 1.0
    if "solid_fraction" in table:
        phi = validators.real(table["solid_fraction"], "friction.solid_fraction",
                              positive=True, maximum=1.0)
    return grain, phi


def _run_table(run, law="constant", geometry="channel", packing=False):
    validators.table(run, "run")
    default = "event" if law == "constant" and not packing else "stepping"
    solver = validators.choice(run.get("solver", default), "run.solver", tuple(SOLVERS))
    if packing and not SOLVERS[solver].packing:
        able = [name for name in SOLVERS if SOLVERS[name].packing]
        why = (" assumes coefficients that are constant between events"
               if solver == "event" else " keeps its coefficients fixed")
        raise InputError("packing", f'[packing] makes friction follow the packing, and solver '
                         f'"{solver}"{why}; use run.solver = '
                         + " or ".join(f'"{a}"' for a in able) + " (the default with [packing])")
    if law not in SOLVERS[solver].laws:
        able = [name for name in SOLVERS if law in SOLVERS[name].laws]
        why = (" (between events the accelerations are no longer constant)"
               if solver == "event" else "")
        raise InputError("run.solver", f'solver "{solver}" cannot run friction.law = "{law}"'
                         f"{why}; use {' or '.join(repr(a) for a in able)}")
    if geometry not in SOLVERS[solver].geometries:
        able = [name for name in SOLVERS if geometry in SOLVERS[name].geometries]
        raise InputError("run.solver", f'solver "{solver}" cannot run geometry = "{geometry}"; '
                         f"use {' or '.join(repr(a) for a in able)}")
    spec = SOLVERS[solver].options
    validators.no_unknown(run, set(RUN_KEYS) | set(spec.names), "run", f" for solver {solver!r}")
    times, t_end = _times(run)
    return {"solver": solver, "times": times, "t_end": t_end, "options": spec.read(run, t_end)}


@dataclass(frozen=True, eq=False)
class Scene:
    """A validated scene. Use :meth:`from_dict` or :func:`load_scene`.

    Attributes hold the scene keys as given (``source``) and the derived
    arrays (``mass``, ``body_force``, ``pressure``, ``mu_s``, ``mu_d``,
    ``times``), all SI units.
    """

    source: dict
    layers: int
    width: float
    gravity: float
    tilt: float
    plate_a: str
    plate_b: str
    onset: str
    profile: dict
    solver: str
    times: np.ndarray
    t_end: float
    mass: np.ndarray
    pressure: np.ndarray
    mu_s: np.ndarray
    mu_d: np.ndarray
    gz: float  # g*cos(tilt): body force per unit mass along the flow
    solver_options: dict = None  # [run] options of the chosen solver, defaults filled in
    friction: str = "constant"  # the friction law, one of LAWS
    mu_2: np.ndarray = None  # mu(I): the coefficient as I -> inf, per interface (N+1)
    i_0: np.ndarray = None  # mu(I): the inertial number of the midpoint, per interface
    interface_density: np.ndarray = None  # rho at each interface (mean of its two layers)
    grain_size: float = None  # mu(I): the grain diameter d_g (m) in I; default the width
    solid_fraction: float = 1.0  # mu(I): phi, so that the grains' density is rho / phi
    geometry: str = "channel"  # one of GEOMETRIES
    area: np.ndarray = None  # area of each interface (N+1) per unit area or pipe length
    packing: object = None  # friction that follows the packing: a dvf.packing.Packing

    @property
    def section_cumulative(self):
        """The share of the cross-section of layers ``1..i``, ``i = 0..N`` (a channel: ``i /
        N``; a pipe: ``i^2 / N^2``), which ``max_plug_area_fraction`` sums."""
        from .observables import section_cumulative

        return section_cumulative(self.layers, self.geometry)

    @property
    def static_capacity(self):
        """``mu_s P area`` per interface: the largest force a stuck interface holds."""
        return self.mu_s * self.pressure * self.area

    @property
    def dynamic_capacity(self):
        """``mu_d P area`` per interface: the force of a sliding interface (constant
        friction)."""
        return self.mu_d * self.pressure * self.area

    @property
    def rate_capacity(self):
        """mu(I) scenes: ``mu_2 P area`` per interface, the force as I -> infinity."""
        return self.mu_2 * self.pressure * self.area

    @property
    def inertial_scale(self):
        """mu(I) scenes: the slip across each interface (m/s) at which ``I = 1``. The shear
        rate across interface ``j`` is ``|dv_j| / d``, and ``I_j = (|dv_j| / d) d_g /
        sqrt(P_j / rho_g)`` with the grain size ``d_g`` and the grains' density ``rho_g =
        rho_j / phi`` (``docs/model.md``), so the scale is ``(d / d_g) sqrt(P_j / rho_g)``:
        ``sqrt(P_j / rho_j)`` with the defaults ``d_g = d``, ``phi = 1``."""
        return self.inertial_scale_at(self.pressure)

    def inertial_scale_at(self, pressure):
        """:attr:`inertial_scale` with the interfaces' pressures ``pressure`` (another
        load of the same layers: an incline at another slope)."""
        rho_grain = self.interface_density / self.solid_fraction
        return np.sqrt(pressure / rho_grain) * (self.width / self.grain_size)

    @property
    def slip_scale(self):
        """mu(I) scenes: ``i_0`` times :attr:`inertial_scale` per interface (m/s), the slip
        at which mu is half-way from mu_s to mu_2."""
        return self.i_0 * self.inertial_scale

    @classmethod
    def from_dict(cls, d):
        """Validate a scene mapping (the TOML table) and derive its arrays."""
        validators.table(d, "scene")
        validators.no_unknown(d, SCENE_KEYS, "")
        law = _law(d)
        for key in ("layers", "width", "density", "pressure", "mu_s", "profile", "run") + (
                ("mu_d",) if law == "constant" else ()):
            if key not in d:
                raise InputError(key, "required")
        if law == "mu_of_i" and "mu_d" in d:
            raise InputError("mu_d", 'not used with friction.law = "mu_of_i" (mu(I) rises from '
                             "mu_s to mu_2): remove it")
        n = validators.integer(d["layers"], "layers", minimum=1)
        if n > MAX_LAYERS:
            raise InputError("layers", f"{n} is more than the solvers index ({MAX_LAYERS}: "
                             "32-bit interface indices)")
        require_memory(BYTES_PER_LAYER * (n + 1), "layers",
                       f"{n} layers (the scene and the solver's state alone)")
        width = validators.real(d["width"], "width", positive=True)
        if isinstance(d["density"], (list, tuple)):
            density = np.array(validators.real_list(d["density"], "density", length=n, positive=True))
        else:
            density = np.full(n, validators.real(d["density"], "density", positive=True))
        gravity = validators.real(d.get("gravity", 9.81), "gravity")
        pressure = validators.real(d["pressure"], "pressure", minimum=0.0)
        geometry = validators.choice(d.get("geometry", "channel"), "geometry", GEOMETRIES)
        pipe = geometry == "pipe"
        tilt = validators.real(d.get("tilt", 0.0), "tilt", minimum=0.0, maximum=90.0)
        if pipe and tilt != 0.0:
            raise InputError("tilt", f"{tilt:g} with geometry = \"pipe\": a tilted pipe's "
                             "weight is not axisymmetric, so its flow is not uni-directional "
                             "shells; a pipe runs along gravity (tilt = 0)")
        plates = (validators.choice(d.get("plate_a", "smooth" if pipe else "rough"), "plate_a",
                                    PLATES),
                  validators.choice(d.get("plate_b", "rough"), "plate_b", PLATES))
        if pipe and plates[0] == "rough":
            raise InputError("plate_a", 'with geometry = "pipe" plate A is the axis, which '
                             'has no area and no friction: make it "smooth" or leave it out')
        onset = validators.choice(d.get("onset", "ratio"), "onset", ONSETS)
        mu_s = _friction(d["mu_s"], "mu_s", n, plates)
        mu_2 = i_0 = None
        grain, phi = width, 1.0
        if law == "constant":
            mu_d = _friction(d["mu_d"], "mu_d", n, plates)
            bad = np.nonzero(mu_d > mu_s)[0]
            if bad.size:
                j = int(bad[0])
                key = "mu_d" if not isinstance(d["mu_d"], (list, tuple)) else f"mu_d[{j}]"
                raise InputError(key, f"mu_d = {mu_d[j]} exceeds mu_s = {mu_s[j]} at "
                                 f"interface {j}")
        else:
            mu_d = mu_s.copy()  # mu(I) at I = 0: what the constant-law code paths read
            mu_2, i_0 = _rate_law(d["friction"], n, plates, mu_s)
            grain, phi = _grain_scale(d["friction"], width, n)
        profile = profiles.validate(d["profile"], n, width=width)
        packing = None
        if "packing" in d:
            packing = packing_law.read(d["packing"], n, law, mu_s, mu_d)
        run = _run_table(d["run"], law, geometry, packing is not None)
        rad = math.radians(tilt)
        cos_t = 0.0 if tilt == 90.0 else math.cos(rad)
        sin_t = math.sin(rad)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is refused below
            if pipe:
                mass = density * (math.pi * width * width) * (2.0 * np.arange(1, n + 1) - 1.0)
                area = 2.0 * math.pi * width * np.arange(n + 1, dtype=float)
            else:
                mass = density * width
                area = np.ones(n + 1)
            load = np.concatenate([[0.0], np.cumsum(mass * gravity * sin_t)])
            p_int = pressure + load
        if not np.all(np.isfinite(mass)):
            raise InputError("width", "density x width overflows float64")
        if np.any(p_int < 0):
            j = int(np.nonzero(p_int < 0)[0][0])
            raise InputError("gravity", f"with this tilt the pressure at interface {j} "
                             f"would be negative ({p_int[j]:.3g})")
        _check_magnitudes(mass, gravity, p_int, (mu_s if mu_2 is None else mu_2) * area,
                          run["t_end"], "mu_s" if mu_2 is None else "friction.mu_2")
        # halves first: the mean of two densities near the float64 limit stays finite
        rho = np.concatenate([[density[0]], 0.5 * density[:-1] + 0.5 * density[1:], [density[-1]]])
        return cls(source=_plain(d), layers=n, width=width, gravity=gravity, tilt=tilt,
                   plate_a=plates[0], plate_b=plates[1], onset=onset, profile=profile,
                   solver=run["solver"], times=run["times"], t_end=run["t_end"],
                   mass=mass, pressure=p_int, mu_s=mu_s,
                   mu_d=mu_d, gz=gravity * cos_t, solver_options=run["options"],
                   friction=law, mu_2=mu_2, i_0=i_0, interface_density=rho,
                   grain_size=grain, solid_fraction=phi, geometry=geometry, area=area,
                   packing=packing)

    @property
    def body_force(self):
        """Body force on each layer along the flow, ``m_i g cos(tilt)``: per unit area of
        plate in a channel, per unit length in a pipe."""
        return self.mass * self.gz

    def initial_velocities(self, members=1, seed=None, first=0, point=None):
        """Initial profiles ``(members, N)`` of members ``first ..``; the streams of
        :func:`dvf.profiles.member_seeds` (``point``: the grid point of a sweep).

        ``seed`` defaults to the profile's own ``seed`` key (0 if it has none).
        """
        if seed is None:
            seed = self.profile.get("seed", 0)
        seeds = profiles.member_seeds(seed, members, first, point)
        return profiles.generate(self.profile, self.layers, self.width, seeds)

    def to_json(self):
        """The scene as JSON text (the provenance record of what was run)."""
        return json.dumps(self.source, sort_keys=True)

    def digest(self):
        return hashlib.sha256(self.to_json().encode()).hexdigest()


def _plain(d):
    """A JSON-friendly deep copy of a scene mapping."""
    if isinstance(d, dict):
        return {str(k): _plain(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_plain(v) for v in d]
    if isinstance(d, np.generic):
        return d.item()
    return d


#: the largest input file read (a scene or sweep of any real size is far smaller)
MAX_INPUT_BYTES = 64 * 2**20


def parse_toml(text, where):
    """Parse TOML text; broken, absurdly nested or dated input is an :class:`InputError`."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(where, f"not valid TOML: {err}") from None
    except RecursionError:
        raise InputError(where, "not valid TOML for dvf: nested too deeply") from None
    if _depth(table) > MAX_DEPTH:
        raise InputError(where, f"not valid TOML for dvf: tables or lists nested more than "
                         f"{MAX_DEPTH} deep (deep dotted keys or headers)")
    validators.no_dates(table)
    return table


#: how deep tables and lists may nest in a scene or sweep file (dvf's own go 3 deep)
MAX_DEPTH = 16


def _depth(value):
    """How deep tables and lists nest in ``value`` (0 for a scalar), without recursion."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, depth = stack.pop()
        children = item.values() if isinstance(item, dict) else item \
            if isinstance(item, list) else None
        if children is None:
            deepest = max(deepest, depth)
            continue
        deepest = max(deepest, depth + 1)
        if depth + 1 > MAX_DEPTH:
            return depth + 1
        stack.extend((child, depth + 1) for child in children)
    return deepest


def read_toml(path):
    """Parse a TOML file; missing, special, unreadable or broken files are an
    :class:`InputError`."""
    path = Path(path)
    if not path.exists():
        raise InputError(str(path), "no such file")
    if not path.is_file():
        raise InputError(str(path), "is not a regular file")
    if path.stat().st_size > MAX_INPUT_BYTES:
        raise InputError(str(path), f"is larger than {MAX_INPUT_BYTES // 2**20} MiB: not a scene "
                         "or sweep file")
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(str(path), f"cannot read: {err}") from None
    return parse_toml(text, str(path))


def load_scene(path):
    """Read and validate a scene file (TOML)."""
    return Scene.from_dict(read_toml(path))
