"""Moreau-Jean time-stepping (physics.md section 6): ``[run] solver = "stepping"``, option ``dt``.

Implicit Euler in velocities; every step is an exact weighted total-variation
proximal problem solved in O(N) by dynamic programming (:mod:`._tv`), so plugs
are exactly equal velocities and the count observables of the exact solver
apply unchanged. First order in ``dt``; exact in one step when both plates are
smooth and ``mu_s = mu_d`` (E6). Static friction enters through the weights:
``mu_s P`` at interfaces that were stuck at the end of the last step, ``mu_d
P`` at sliding ones. ``event_count`` of the result counts steps.
"""

import time

import numpy as np

from ..errors import RunError
from . import _stepping as S
from .event import EventResult, initial_batch

NAME = "stepping"


def solve(scene, v0, *, velocity=True, forces=False, events=False, diagnostics=False,
          dt=None, max_steps=None, progress=None, **_ignored):
    """Run the time-stepping solver on ``v0`` (members x N); same result as the exact solver.

    ``dt`` overrides ``[run] dt``. Forces, event logs and diagnostics are not
    available (their arrays stay empty).
    """
    v0 = initial_batch(scene, v0)
    members, n = v0.shape
    opts = scene.solver_options or {}
    dt = float(dt if dt is not None else opts.get("dt", scene.t_end / 1000))
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    times = np.asarray(scene.times, dtype=float)
    nt = times.size
    if max_steps is None:
        max_steps = int(min(2**62, scene.t_end / dt + 2 * nt + 10))
    vel_out = np.full((members, nt, n) if velocity else (members, 1, 1), np.nan)
    counts = np.full((members, nt, 4), -1, np.int64)
    extw = np.full((members, nt), np.nan)
    scalars = np.zeros((members, 2))
    status = np.zeros(members, np.int64)
    cd = scene.mu_d * scene.pressure
    cs = scene.mu_s * scene.pressure
    t0 = time.perf_counter()
    S.run_steps(v0, np.ascontiguousarray(scene.mass, dtype=float), float(scene.gz), cd, cs,
                scene.plate_a == "rough", scene.plate_b == "rough", times, dt, max_steps,
                bool(velocity), vel_out, counts, extw, scalars, status)
    wall = np.full(members, (time.perf_counter() - t0) / members)
    if status.any():
        raise RunError(f"member {int(np.nonzero(status)[0][0])}: more than {max_steps} steps")
    return EventResult(
        times=times, velocity=vel_out if velocity else None, interface_force=None,
        cluster_count=counts[:, :, 0], plug_count=counts[:, :, 1],
        max_plug_width=counts[:, :, 2], extremal_plug_count=counts[:, :, 3],
        extremal_plug_width=extw, convergence_time=scalars[:, 0],
        event_count=scalars[:, 1].astype(np.int64),
        ambiguous_onsets=np.zeros(members, np.int64), wall_time=wall, split_checks=False,
        initial_velocity=v0)
