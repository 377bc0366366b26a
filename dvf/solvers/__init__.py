"""Solvers behind one signature: ``solve(scene, v0, **options) -> result``.

``SOLVERS`` maps the ``[run] solver`` name of a scene to its module; each
module has ``NAME`` and ``solve``. The result carries the count observables on
the output times and per-member scalars (see :class:`.event.EventResult`).
"""

from . import event

SOLVERS = {event.NAME: event}


def get(name):
    """The solver module registered as ``name`` (ValueError listing the valid names)."""
    try:
        return SOLVERS[name]
    except KeyError:
        raise ValueError(f"unknown solver {name!r}; valid: {', '.join(SOLVERS)}") from None


def solve(scene, v0, **options):
    """Run ``scene``'s solver on initial profiles ``v0`` (members x N)."""
    return get(scene.solver).solve(scene, v0, **options)
