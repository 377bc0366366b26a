"""The Python entry points: :func:`simulate` and :func:`as_scene`."""

import os
import shlex
import sys

import numpy as np

from . import solvers, store
from .errors import InputError
from .scene import MAX_SPEED, Scene, load_scene, require_memory


def as_scene(scene):
    """A :class:`Scene` from a Scene, a mapping (the TOML table) or a path to a TOML file."""
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, (str, os.PathLike)):
        return load_scene(scene)
    return Scene.from_dict(scene)


def check_initial(v0):
    """Refuse initial profiles that overflow (huge amplitudes) before anything runs."""
    with np.errstate(invalid="ignore"):
        if not np.all(np.isfinite(v0)) or np.abs(v0).max() > MAX_SPEED:
            raise InputError("profile", f"initial velocities beyond {MAX_SPEED:g} m/s "
                             "(or overflowing float64): scale the amplitude or mean down")


def run_members(scene, *, seed=None, members=1, first=0, point=None, **solve_options):
    """The one run path: seeds, initial profiles, their guard, the scene's solver.

    Members ``first .. first+members-1`` of the streams of
    :func:`dvf.profiles.member_seeds` (``point``: a sweep's grid point); ``seed``
    defaults to the profile's ``seed`` key. ``solve_options`` go to the solver
    (``velocity``, ``forces``, ``events``, ``progress``, ...). Returns its
    :class:`~dvf.solvers.base.BatchResult`. Used by :func:`simulate`, ``dvf run``
    and every sweep task.
    """
    check_output_memory(scene, members, velocity=solve_options.get("velocity", True),
                        forces=solve_options.get("forces", False))
    v0 = scene.initial_velocities(members, seed=seed, first=first, point=point)
    check_initial(v0)
    return solvers.solve(scene, v0, **solve_options)


def check_output_memory(scene, members, velocity=True, forces=False):
    """Refuse a run whose kept outputs could not be allocated, before allocating them."""
    nt, n = scene.times.size, scene.layers
    per_member = 8 * nt * ((n if velocity else 0) + (n + 1 if forces else 0) + 6) + 8 * n
    what = "velocity" if velocity else "forces" if forces else "observables"
    require_memory(members * per_member, "run.samples",
                   f"{members} member(s) x {nt} output times x {n} layers of {what}",
                   ": keep fewer output times, or no velocity")


def simulate(scene, *, member=0, seed=None, velocity=True, forces=False, events=True,
             progress=None, history=None):
    """Run one member of a scene and return the ``dvf run`` dataset.

    Parameters
    ----------
    scene : Scene, dict or path
        The scene (validated here; bad input raises :class:`dvf.InputError`).
    member : int
        Which member of the profile's random stream to run (member ``k`` uses
        the ``SeedSequence`` child ``k`` of ``seed``); deterministic profiles
        ignore it.
    seed : int or None
        Master seed; default the profile's ``seed`` key (0 if it has none).
    velocity, forces, events : bool
        Keep ``velocity(t, layer)``, ``interface_force(t, interface)``
        and the event log.
    progress : callable or None
        Passed to the solver (the contract in :mod:`dvf.solvers.base`).
    history : str or None
        Recorded as the ``history`` attribute; default the Python call.

    Returns
    -------
    xarray.Dataset
        Variables and attributes as in ``docs/formats.md`` ("``dvf run`` dataset").
    """
    where = (repr(str(scene)) if isinstance(scene, (str, os.PathLike)) else None)
    scene = as_scene(scene)
    if seed is None:
        seed = scene.profile.get("seed", 0)
    result = run_members(scene, seed=seed, first=member, velocity=velocity, forces=forces,
                         events=events, progress=progress)
    if history is None:
        where = where or f"a scene with SHA-256 {scene.digest()}"
        history = store.history_line(f"dvf.simulate({where}, member={member}, seed={seed}) "
                                     f"in {shlex.join(sys.argv)}")
    return store.run_dataset(scene, result, row=0, member=member, seed=seed, history=history)
