"""Every registered solver against the exact results E1, E2 and E7, and the contract.

A solver added to ``dvf.solvers.SOLVERS`` is tested here without a new test list:
it runs each scene with its own defaults and must agree within the ``tolerance``
its ``SOLVER`` declares (relative to the largest speed for velocities, to the exact
time for E2).
"""

import numpy as np
import pytest

import dvf
import dvf.scene
from dvf.solvers import SOLVERS, WORK_COUNTERS
from dvf.solvers.base import BatchResult
from dvf.observables import SCHEMA
from helpers import channel, values

N = 20
RHO, D, P, MU_D, G = 1.0, 0.01, 1.0, 0.3, 9.81


def _scene(solver, profile, gravity=G, t_end=1.0, samples=21):
    return dvf.Scene.from_dict(channel(N, profile, width=D, density=RHO, pressure=P,
                                       mu_d=MU_D, mu_s=MU_D if solver == "regularized" else 0.5,
                                       gravity=gravity, run={"solver": solver, "t_end": t_end,
                                                             "samples": samples}))


def _run(scene):
    res = SOLVERS[scene.solver].solve(scene, scene.initial_velocities(1))
    assert isinstance(res, BatchResult)
    return res


@pytest.fixture(params=sorted(SOLVERS))
def solver(request):
    return request.param


def test_declares_the_contract(solver):
    module = SOLVERS[solver]
    assert module.name == solver
    assert module.work in WORK_COUNTERS
    assert 0 < module.tolerance < 1
    assert module.description and "\n" not in module.description
    assert set(module.laws) <= set(dvf.scene.LAWS) and "constant" in module.laws
    assert set(module.geometries) <= set(dvf.scene.GEOMETRIES)
    scene = _scene(solver, values(np.linspace(4.0, 6.0, N)))
    res = _run(scene)
    assert set(res.observables) == {o.name for o in SCHEMA}
    for obs in SCHEMA:
        assert res.observables[obs.name].dtype == np.dtype(obs.dtype)
        assert res.observables[obs.name].shape == (1, scene.times.size)
    assert res.work_count.shape == (1,) and res.work_count[0] > 0
    assert set(scene.solver_options) == set(module.options.names)
    with pytest.raises(TypeError, match="unknown option"):
        module.solve(scene, scene.initial_velocities(1), no_such_option=1)


def test_e1_rigid_plug(solver):
    """E1: one plug between rough plates, dV/dt = g - 2 mu_d P / (rho L)."""
    v0 = 2.0
    scene = _scene(solver, values([v0] * N))
    res = _run(scene)
    expect = v0 + (G - 2 * MU_D * P / (RHO * N * D)) * scene.times
    err = np.abs(res.velocity[0] - expect[:, None]).max() / expect.max()
    assert err <= SOLVERS[solver].tolerance, err
    assert np.all(res.observables["cluster_count"][0] == 1)


def test_convergence_time_of_a_stack_that_starts_as_one_cluster(solver):
    """docs/model.md, convergence time: 0 for a plug that stays one (E1), and not 0 for
    one that breaks at once: six layers sliding on a rough plate B (mu_d 0.5) with weak
    interfaces inside (mu_s 0.1 < the 0.42 P the plate's drag needs at the fifth), plate
    A smooth, g = 0; they are not one cluster again by t_end."""
    assert _run(_scene(solver, values([2.0] * N))).convergence_time[0] == 0.0
    n = 6
    weak = solver != "regularized"  # regularized runs mu_s = mu_d (no static bound)
    scene = dvf.Scene.from_dict({
        "layers": n, "width": D, "density": RHO, "pressure": P, "gravity": 0.0,
        "plate_a": "smooth", "plate_b": "rough",
        "mu_d": [0.0] + [0.05] * (n - 1) + [0.5],
        "mu_s": [0.0] + [0.1 if weak else 0.05] * (n - 1) + [0.6 if weak else 0.5],
        "profile": {"kind": "values", "values": [1.0] * n},
        "run": {"solver": solver, "t_end": 0.02, "samples": 5}})
    res = _run(scene)
    assert np.isnan(res.convergence_time[0])
    assert np.all(res.observables["cluster_count"][0, 1:] > 1)


def test_e2_graded_profile_time_to_one_plug(solver):
    """E2, eq. (8): T = rho d / (2 mu_d P) sum_m (v0_m - v0_1)."""
    v0 = 5.0 + np.linspace(0.0, 1.0, N) ** 1.5
    T = RHO * D / (2 * MU_D * P) * np.sum(v0 - v0[0])
    scene = _scene(solver, values(v0), t_end=2 * T)
    res = _run(scene)
    err = abs(res.convergence_time[0] / T - 1)
    assert err <= SOLVERS[solver].tolerance, err


def test_e7_plug_stops_at_the_plates(solver):
    """E7 with g = 0: a plug at V0 stops at T = N rho d V0 / (2 mu_d P) and stays."""
    v0 = 1.0
    T = N * RHO * D * v0 / (2 * MU_D * P)
    scene = _scene(solver, values([v0] * N), gravity=0.0, t_end=2 * T)
    res = _run(scene)
    expect = np.maximum(v0 * (1 - scene.times / T), 0.0)
    err = np.abs(res.velocity[0] - expect[:, None]).max() / v0
    assert err <= SOLVERS[solver].tolerance, err


def test_progress_is_reported_for_every_member(solver):
    scene = _scene(solver, values(np.linspace(4.0, 6.0, N)))
    calls = []
    SOLVERS[solver].solve(scene, scene.initial_velocities(3), progress=lambda *a: calls.append(a))
    done = [c[0] for c in calls]
    assert done == sorted(done) and done[-1] == 3 and all(c[1] == 3 for c in calls)
    assert {1, 2} <= set(done) or solver == "event"  # the event solver reports per kernel call


def test_a_solver_keeps_what_it_declares_and_nothing_else(solver):
    """Forces, the event log and diagnostics are kept where asked and declared (``keeps``);
    asked of a solver that cannot keep them, they stay None / empty. Its extras are
    per-member arrays of the names it declares."""
    module = SOLVERS[solver]
    scene = _scene(solver, values(np.linspace(4.0, 6.0, N)), t_end=0.2, samples=5)
    v0 = scene.initial_velocities(2)
    res = module.solve(scene, v0, velocity=False, forces=True, events=True, diagnostics=True)
    assert res.velocity is None
    assert (res.interface_force is not None) == ("forces" in module.keeps)
    assert bool(res.events) == ("events" in module.keeps)
    assert bool(res.diagnostics) == ("diagnostics" in module.keeps)
    if res.events:
        assert set(np.unique(res.events["kind"])) <= set(range(len(module.event_kinds)))
    assert set(res.extras) <= set(module.extras)
    assert all(a.shape == (2,) for a in res.extras.values())
    plain = module.solve(scene, v0)
    assert plain.interface_force is None and not plain.events and not plain.diagnostics


def test_solving_a_scene_loads_its_solver_only():
    """Importing dvf.scene loads neither numba nor any solver; a scene file asks for its
    own solver only (the registry imports by module path on first use)."""
    import subprocess
    import sys

    code = ("import sys, dvf.scene; "
            "assert 'numba' not in sys.modules, 'numba'; "
            "assert not any(m.startswith('dvf.solvers.') for m in sys.modules), 'solver'; "
            "dvf.scene.Scene.from_dict({'layers': 3, 'width': 0.01, 'density': 1.0, "
            "'pressure': 1.0, 'mu_d': 0.3, 'mu_s': 0.5, 'profile': {'kind': 'values', "
            "'values': [1.0, 2.0, 3.0]}, 'run': {'solver': 'regularized', 't_end': 1.0}}); "
            "assert 'dvf.solvers.regularized' in sys.modules; "
            "assert 'dvf.solvers.event' not in sys.modules, 'event'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_kernel_cache_stamps_follow_what_a_kernel_inlines(tmp_path, monkeypatch):
    """A cached kernel's stamp (numba's own index compares it) is the digest of its file,
    its folder's kernel files and the shared sources: a new solver folder, with its
    __init__.py and kernels, leaves the event kernel's stamp alone, and an edit of a
    kernel file of its folder or of a shared source changes it. Nothing is deleted."""
    from dvf import jit

    (tmp_path / "jit.py").write_text("# jit settings\n")
    (tmp_path / "observables.py").write_text("# observables\n")
    monkeypatch.setattr(jit, "SHARED_SOURCES", (tmp_path / "jit.py", tmp_path / "observables.py"))
    event = tmp_path / "solvers" / "event"
    event.mkdir(parents=True)
    (event / "__init__.py").write_text("")
    (event / "_kernel.py").write_text("# kernel\n")
    (event / "_heap.py").write_text("# heap\n")
    stamp = jit.source_digest(event / "_kernel.py")
    assert jit.source_digest(event / "_heap.py") == stamp  # one folder, one stamp
    other = tmp_path / "solvers" / "new"
    other.mkdir()
    (other / "__init__.py").write_text("NAME = 'new'\n")
    (other / "_kernel.py").write_text("# another kernel\n")
    (event / "__init__.py").write_text("# the front end, edited: kernels do not inline it\n")
    assert jit.source_digest(event / "_kernel.py") == stamp
    (event / "_heap.py").write_text("# heap, edited\n")
    edited = jit.source_digest(event / "_kernel.py")
    assert edited != stamp
    (tmp_path / "observables.py").write_text("# observables, edited\n")
    assert jit.source_digest(event / "_kernel.py") not in (stamp, edited)


def test_dvf_kernels_use_the_stamping_locator():
    """Every cached dvf kernel is located by :class:`dvf.jit.KernelCacheLocator` (a
    source tree that is writable), and numba's locators stay in place for other code."""
    from dvf import jit
    from dvf.solvers.event import _run

    classes = jit.CACHE_IMPL._locator_classes
    assert classes[:2] == [jit.KernelDirLocator, jit.KernelCacheLocator]
    assert jit.IN_TREE in classes and jit.USER_DIR in classes
    locator = _run.run_batch._cache._impl.locator  # the dispatcher's cache, as numba made it
    assert isinstance(locator, jit.KernelCacheLocator)
    assert locator.get_source_stamp() == jit.source_digest(_run.__file__)


def test_a_scene_is_refused_by_a_solver_that_does_not_declare_its_law_or_geometry(monkeypatch):
    """The scene reads a solver's declared capabilities: a geometry or friction law it
    does not list is refused before any work, naming run.solver and who can."""
    import dataclasses

    SOLVERS["regularized"]  # loaded, so that the replacement below is what the scene reads
    channel_only = dataclasses.replace(SOLVERS["regularized"], geometries=("channel",))
    monkeypatch.setitem(SOLVERS._entries, "regularized", channel_only)
    pipe = {"layers": 4, "width": 0.01, "density": 1.0, "pressure": 1.0, "mu_d": 0.3,
            "mu_s": 0.3, "geometry": "pipe", "plate_a": "smooth",
            "profile": {"kind": "values", "values": [1.0, 2.0, 3.0, 4.0]},
            "run": {"solver": "regularized", "t_end": 1.0}}
    with pytest.raises(dvf.InputError, match="cannot run geometry") as err:
        dvf.Scene.from_dict(pipe)
    assert err.value.key == "run.solver" and "'event'" in str(err.value)
    dvf.Scene.from_dict({**pipe, "run": {"solver": "event", "t_end": 1.0}})
    with pytest.raises(dvf.InputError, match="cannot run friction.law"):
        dvf.Scene.from_dict({**{k: v for k, v in pipe.items() if k != "mu_d"},
                             "geometry": "channel", "plate_a": "rough",
                             "friction": {"law": "mu_of_i", "mu_2": 0.6, "i_0": 0.3},
                             "run": {"solver": "event", "t_end": 1.0}})


def test_numba_cache_dir_is_honoured(tmp_path):
    """With NUMBA_CACHE_DIR set (a read-only install, or a benchmark of the first
    compilation), dvf's kernels are cached there, stamped the same way."""
    import os
    import subprocess
    import sys

    code = ("from dvf.solvers.event import _run; from dvf import jit; "
            "loc = _run.run_batch._cache._impl.locator; "
            "assert isinstance(loc, jit.KernelDirLocator), type(loc); "
            f"assert loc.get_cache_path().startswith({str(tmp_path)!r}); "
            "assert loc.get_source_stamp() == jit.source_digest(_run.__file__)")
    subprocess.run([sys.executable, "-c", code], check=True,
                   env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)))
