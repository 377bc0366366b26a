"""Reading a sweep dataset: its grid and the scene of every point, from the dataset alone.

Fits and reports use :func:`grid_of` and never the runner: a dataset written by
``dvf sweep`` carries the sweep's text, the grid keys (``dvf_key`` on each
coordinate), the scene of every grid point as run (``scene``, JSON) and the
point's seed index (``point``).
"""

import itertools
import json

from .. import store
from ..errors import InputError
from ..scene import Scene
from .spec import read_toml_text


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
