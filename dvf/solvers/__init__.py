"""Solvers behind one contract and template (:mod:`dvf.solvers.base`).

:data:`SOLVERS` maps the ``[run] solver`` name of a scene to its
:class:`~dvf.solvers.base.Solver`, each named here by module path and imported the
first time it is asked for (``import dvf.scene`` loads no numba). Adding a solver:
write its module (or subpackage) to the contract, defining ``SOLVER``, and add one
line to :data:`REGISTRY`; scenes, the run path, the store, sweeps, reports and the
generic tests pick it up from there.
"""

from ..registry import Registry

__all__ = ["REGISTRY", "SOLVERS", "WORK_COUNTERS", "extras", "get", "solve"]

#: solver name -> ``module:SOLVER``
REGISTRY = {
    "event": "dvf.solvers.event:SOLVER",
    "stepping": "dvf.solvers.stepping:SOLVER",
    "regularized": "dvf.solvers.regularized:SOLVER",
}

SOLVERS = Registry("solver", paths=REGISTRY)

#: work counters a solver may fill: name -> what one count is (for messages)
WORK_COUNTERS = {"n_events": "events", "n_steps": "steps",
                 "n_rhs": "right-hand-side evaluations"}


def get(name):
    """The solver registered as ``name`` (ValueError listing the valid names)."""
    return SOLVERS.get(name)


def solve(scene, v0, **options):
    """Run ``scene``'s solver on initial profiles ``v0`` (members x N)."""
    return get(scene.solver).solve(scene, v0, **options)


def extras():
    """Every solver's per-member extras, name -> ``(long_name, units, comment)``."""
    out = {}
    for name in SOLVERS:
        out.update(SOLVERS[name].extras)
    return out
