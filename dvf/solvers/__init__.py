"""Solvers behind one signature: ``solve(scene, v0, **options) -> result``.

``SOLVERS`` maps the ``[run] solver`` name of a scene to its module; each
module has ``NAME`` and ``solve``. The result carries the count observables on
the output times and per-member scalars (see :class:`.event.EventResult`).
"""

import hashlib
from pathlib import Path


def _drop_stale_kernel_cache():
    """Delete numba's cached kernels when any kernel source changed.

    Numba keys a cached function on its own file only; the event loop inlines
    functions from the other kernel modules, so editing one of those would
    otherwise leave a stale compiled loop in ``__pycache__``.
    """
    here = Path(__file__).parent
    try:
        sources = sorted(here.glob("_*.py")) + [here.parent / "observables.py"]  # inlined too
        digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources))
        cache = here / "__pycache__"
        stamp = cache / "dvf-kernels.sha256"
        if stamp.is_file() and stamp.read_text() == digest.hexdigest():
            return
        for stale in cache.glob("_*.nb[ic]"):
            stale.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        pass


_drop_stale_kernel_cache()

from . import event, regularized, stepping  # noqa: E402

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
