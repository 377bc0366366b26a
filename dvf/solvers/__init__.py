"""Solvers behind one contract (:mod:`dvf.solvers.base`): ``solve(scene, v0, ...) -> BatchResult``.

``SOLVERS`` maps the ``[run] solver`` name of a scene to its module. Adding a
solver: write its subpackage (or module) to the contract and add it to the
tuple below; the scene, the run path, the store, sweeps and the generic tests
pick it up from there.
"""

import hashlib
from pathlib import Path


def _kernel_sources(folder):
    """The kernel modules of ``folder`` (``_name.py``; never ``__init__.py``)."""
    return sorted(p for p in Path(folder).glob("_*.py") if not p.name.startswith("__"))


def _drop_stale_kernel_cache(here=None):
    """Delete a solver folder's cached numba kernels when a source they inline changed.

    Numba keys a cached function on its own file only; a kernel inlines functions from
    the other kernel files of its folder, from ``_jit.py`` and from
    :mod:`dvf.observables`, so editing one of those would otherwise leave a stale
    compiled kernel in that folder's ``__pycache__``. Each folder keeps the digest of
    those sources (``dvf-kernels.sha256``) and loses its cache only when its own digest
    changes: adding or editing another solver's folder leaves it alone.
    """
    here = Path(here or Path(__file__).parent)
    try:
        shared = _kernel_sources(here) + [here.parent / "observables.py"]  # inlined too
        folders = sorted({p.parent for p in here.rglob("_*.py")
                          if not p.name.startswith("__") and p.parent != here})
        for folder in folders:
            sources = _kernel_sources(folder) + shared
            digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
            cache = folder / "__pycache__"
            stamp = cache / "dvf-kernels.sha256"
            if stamp.is_file() and stamp.read_text() == digest:
                continue
            for stale in cache.glob("*.nb[ic]"):
                stale.unlink(missing_ok=True)
            cache.mkdir(exist_ok=True)
            stamp.write_text(digest)
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        pass


_drop_stale_kernel_cache()

from . import event, regularized, stepping  # noqa: E402
from .base import WORK_COUNTERS  # noqa: E402

__all__ = ["SOLVERS", "WORK_COUNTERS", "get", "solve"]

#: the registry: one entry per solver module
SOLVERS = {module.NAME: module for module in (event, stepping, regularized)}


def get(name):
    """The solver module registered as ``name`` (ValueError listing the valid names)."""
    try:
        return SOLVERS[name]
    except KeyError:
        raise ValueError(f"unknown solver {name!r}; valid: {', '.join(SOLVERS)}") from None


def solve(scene, v0, **options):
    """Run ``scene``'s solver on initial profiles ``v0`` (members x N)."""
    return get(scene.solver).solve(scene, v0, **options)
