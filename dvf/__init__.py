"""dvf: exact simulation of da Vinci fluids (dense granular flow as Coulomb-friction layers).

Public API (``docs/api.md`` has a runnable example of each):

* runs: :class:`Scene`, :func:`load_scene`, :func:`as_scene`, :func:`simulate`,
  :func:`cluster_stats`;
* sweeps: :func:`load_sweep`, :func:`run_sweep` (``dvf.study.sweep``);
* fits: :func:`fit_dataset`, :class:`FitOptions`, :func:`with_omitted`
  (``dvf.study.fit``);
* reports: :func:`write_report` (``dvf.study.report``);
* files: :func:`write_netcdf`, the atomic, compressed, CF-encoded write every
  dvf dataset goes through;
* errors: :class:`InputError` (bad input, refused before work), :class:`RunError`.

Every name but the version and the errors is imported on first use, so that
``import dvf`` loads neither numba nor xarray nor dask.
"""

from ._version import __version__
from .errors import InputError, RunError

#: the public names, by the module that defines them (imported on first use)
_LAZY = {
    "Scene": ("dvf.scene", "Scene"),
    "load_scene": ("dvf.scene", "load_scene"),
    "as_scene": ("dvf.api", "as_scene"),
    "simulate": ("dvf.api", "simulate"),
    "cluster_stats": ("dvf.observables", "cluster_stats"),
    "write_netcdf": ("dvf.store", "write_netcdf"),
    "load_sweep": ("dvf.study.sweep", "load_sweep"),
    "run_sweep": ("dvf.study.sweep", "run_file"),
    "fit_dataset": ("dvf.study.fit", "fit_dataset"),
    "FitOptions": ("dvf.study.fit", "FitOptions"),
    "with_omitted": ("dvf.study.fit", "with_omitted"),
    "write_report": ("dvf.study.report", "write_report"),
}

__all__ = ["Scene", "load_scene", "as_scene", "simulate", "cluster_stats", "load_sweep",
           "run_sweep", "fit_dataset", "FitOptions", "with_omitted", "write_report",
           "write_netcdf", "InputError", "RunError", "__version__"]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'dvf' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
