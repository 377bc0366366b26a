"""The output of a sweep: the tasks' arrays combined into one netCDF dataset.

:class:`Assembly` collects the count arrays as tasks arrive; :func:`write_output`
writes them with the grid coordinates (units and long names from
:data:`KEY_META`), the scene of every point and the velocity histories copied
from the journal block by block. :func:`output_attrs` and :func:`made_by` tell
whether an existing file is this sweep's own output (the replacement rule).
"""

from pathlib import Path

import numpy as np
import xarray as xr

from .. import store
from .._version import __version__
from ..errors import InputError
from .spec import Sweep, read_toml_text


SCENE_ATTRS = store.attrs("scene of the grid point", comment="the scene of the grid point "
                          "as it was run, as JSON")


POINT_ATTRS = store.attrs("grid point index", "1", "flat index p of the grid point, C order "
                          "over the grid keys; its members' seeds are "
                          "SeedSequence(seed, spawn_key=(p, k))")


def output_attrs(output):
    """The global attributes of the dataset at ``output`` (None: none there, or not
    netCDF, or truncated)."""
    if not Path(output).is_file():
        return None
    try:
        with store.NETCDF_LOCK, xr.open_dataset(output) as ds:
            return dict(ds.attrs)
    except Exception:  # not netCDF, truncated
        return None


def made_by(attrs, sweep):
    """Whether dataset attributes ``attrs`` are those of ``sweep``'s output by this code."""
    return (attrs is not None and attrs.get("sweep_sha256") == sweep.digest
            and attrs.get("dvf_code_sha256") == store.code_digest())


def finished_sweep(output):
    """The sweep of a finished output whose parts were removed, or None."""
    attrs = output_attrs(output)
    text = attrs.get("sweep") if attrs else None
    if not isinstance(text, str):
        return None
    try:
        sw = Sweep(read_toml_text(text), text)
    except (ValueError, KeyError, TypeError, InputError):  # not a sweep dvf can read
        return None
    return sw if made_by(attrs, sw) else None


class Assembly:
    """The output's per-member arrays (grid..., member, ...), filled task by task as
    results arrive; the histories (velocity, packing) stay in the journal, and only their
    records are kept (:func:`write_output` copies them into the output block by block)."""

    def __init__(self, sweep):
        self.sweep = sweep
        self.shape = sweep.shape + (sweep.members,)
        self.arrays, self.records = {}, {}

    def add(self, task, arrays, record):
        p, first, count = task
        at = (np.unravel_index(p, self.sweep.shape) if self.sweep.keys else ()) + (
            slice(first, first + count),)
        for name, a in arrays.items():
            if name in HISTORIES:
                continue
            if name not in self.arrays:
                self.arrays[name] = np.zeros(self.shape + a.shape[1:], dtype=a.dtype)
            self.arrays[name][at] = a
        if self.sweep.velocity:
            self.records[task] = record

    def variables(self):
        """The per-member variables (every task's members filled: a sweep cannot swap
        solvers or friction laws between points, so all its records hold one set)."""
        out = {}
        for name, a in self.arrays.items():
            dims = tuple(self.sweep.dims) + store.MEMBER_DIMS[:a.ndim - len(self.sweep.dims)]
            out[name] = xr.Variable(dims, a, store.member_attrs(name))
        return out


#: the per-member arrays kept in the journal and copied into the output block by block
#: (the member index rides along): velocity (..., layer) and packing (..., interface)
HISTORIES = ("member", "velocity", "packing")


def kept_history(sweep, book, records, name):
    """The history ``name`` as a dask array over the journal's records, each a block read
    from the file when it is written: ``"velocity"`` (grid..., member, t, layer), NaN
    beyond a point's last layer, or ``"packing"`` (grid..., member, t, interface), NaN
    beyond its last interface."""
    import dask.array as da

    nt, n_max = len(sweep.times), max(sweep.layers) + (name == "packing")
    whole = book.mapped()
    by_point = [[] for _ in range(sweep.n_points)]
    for task in sweep.tasks():
        by_point[task[0]].append(task)
    for p, tasks in enumerate(by_point):
        blocks = []
        for task in tasks:
            rec = records[task]
            v = book.view(rec, name, whole)
            block = da.from_array(v, chunks=v.shape, name=f"journal-{name}-{rec.payload_at}")
            if v.shape[2] < n_max:
                pad = da.full((v.shape[0], nt, n_max - v.shape[2]), np.nan, chunks=-1)
                block = da.concatenate([block, pad], axis=2)
            blocks.append(block)
        by_point[p] = da.concatenate(blocks, axis=0)
    return da.stack(by_point).reshape(sweep.shape + (sweep.members, nt, n_max))


def scene_texts(sweep):
    """Every point's scene as run, as JSON (0.5 ms a point: built while tasks run)."""
    return np.array([sweep.scene(p).to_json() for p in range(sweep.n_points)], dtype=object)


def write_output(sweep, asm, book, output, history, scenes=None):
    """Write the sweep's dataset, dimensions (grid keys..., member, t), from the arrays
    filled as tasks finished (:class:`Assembly`) and, for velocity, the journal
    ``book``; a point with fewer layers has NaN beyond its last one. ``scenes``: the
    points' :func:`scene_texts`, if made already."""
    dims = list(sweep.dims)
    data = asm.variables()
    coords = {dim: xr.Variable(dim, np.asarray(values), grid_attrs(key))
              for key, dim, values in zip(sweep.keys, sweep.dims, sweep.values)}
    for key, values in zip(sweep.zip_keys[1:], sweep.zip_values[1:]):  # along the zip axis
        coords[store.dim_name(key)] = xr.Variable(sweep.dims[-1], np.asarray(values),
                                                  grid_attrs(key, "zip"))
    coords["member"] = store.member_coord(np.arange(sweep.members))
    coords[store.TIME] = store.time_coord(sweep.times)
    if sweep.velocity:
        coords["layer"] = store.layer_coord(max(sweep.layers))
        data["velocity"] = xr.Variable(dims + ["member", store.TIME, "layer"],
                                       kept_history(sweep, book, asm.records, "velocity"),
                                       store.member_attrs("velocity"))
        if sweep.scene(0).packing is not None:  # every point has [packing], or none
            coords["interface"] = xr.Variable("interface", np.arange(max(sweep.layers) + 1,
                                              dtype=np.int32), store.attrs("interface", "1"))
            data["packing"] = xr.Variable(dims + ["member", store.TIME, "interface"],
                                          kept_history(sweep, book, asm.records, "packing"),
                                          store.member_attrs("packing"))
    scenes = scene_texts(sweep) if scenes is None else scenes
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
    "packing.phi_0": ("initial solid fraction", "1"),
    "packing.phi_c": ("critical solid fraction", "1"),
    "packing.dilatancy": ("dilatancy constant", "1"),
    "packing.a": ("slope of phi_eq in I", "1"),
    "profile.mean": ("mean initial velocity", "m s-1"),
    "profile.amplitude": ("initial velocity amplitude", "m s-1"),
    "profile.hurst": ("Hurst exponent of the initial profile", "1"),
    "profile.correlation": ("correlation length of the initial profile", "m"),
    "profile.seed": ("profile seed", "1"),
    "run.dt": ("time step", "s"), "run.eps": ("regularization velocity eps", "m s-1"),
    "run.rtol": ("relative tolerance", "1"), "run.atol": ("absolute tolerance", "m s-1"),
    "run.plug_tol": ("plug velocity tolerance", "m s-1"),
    "run.max_events": ("events a member may take", "1"),
}


def grid_attrs(key, table="grid"):
    """Attributes of the coordinate of the swept scene key ``key``: its name, units and
    the key itself (``dvf_key``); ``table``: where the sweep sets it (grid or zip)."""
    name, units = KEY_META.get(key, (key, None))
    where = "grid" if table == "grid" else "zip (paired with the others of its [zip])"
    return store.attrs(name[:store.LONG_NAME_MAX], units, comment=f"the scene key {key} of "
                       f"the sweep's {where}", dvf_key=key)
