"""Friction that follows the packing (docs/model.md, "Friction that follows the packing"):
the exact results of the stepping solver with [packing], its refusals and its datasets."""

import math

import numpy as np
import pytest
import xarray as xr
from scipy.integrate import solve_ivp

import dvf
from dvf import packing
from dvf.solvers import stepping
from dvf.study import theory
from helpers import assert_cf, channel, values

MU_S, MU_2, I_0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279
WHITE = {"kind": "white", "mean": 1.0, "amplitude": 0.5, "seed": 7}


def _run(table, members=1, **kw):
    sc = dvf.Scene.from_dict(table)
    return sc, stepping.solve(sc, sc.initial_velocities(members), **kw)


def _mu_of_i_channel(**extra):
    scene = channel(60, WHITE, density=1500.0, pressure=100.0, width=1e-3,
                    run={"t_end": 0.05, "samples": 6, "dt": 1e-3}, **extra)
    del scene["mu_d"]
    scene["friction"] = {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3}
    return scene


def _scenes():
    """A constant-friction channel (with mu_s > mu_d: the stick checks work) and a mu(I)
    channel, both white noise."""
    yield "constant", channel(60, WHITE, density=1500.0, pressure=100.0, width=1e-3,
                              run={"t_end": 0.05, "samples": 6, "dt": 1e-4,
                                   "solver": "stepping"})
    yield "mu_of_i", _mu_of_i_channel()


@pytest.mark.parametrize("law,scene", list(_scenes()), ids=["constant", "mu_of_i"])
def test_no_dilatancy_or_a_critical_start_is_the_scene_without_packing_bit_for_bit(law, scene):
    """K = 0, or phi_0 = phi_eq everywhere (phi_c with constant friction, and with mu(I)
    at a = 0): every output identical to the run without [packing], the packing kept
    at phi_0 exactly."""
    _, plain = _run(scene, members=2)
    for table in ({"phi_0": 0.62, "phi_c": 0.58, "dilatancy": 0.0},
                  {"phi_0": 0.58, "phi_c": 0.58, "dilatancy": 3.0}):
        sc, res = _run({**scene, "packing": table}, members=2)
        assert sc.solver == "stepping"
        assert np.array_equal(res.velocity, plain.velocity)
        for name, obs in plain.observables.items():
            assert np.array_equal(res.observables[name], obs, equal_nan=True), name
        assert np.array_equal(res.convergence_time, plain.convergence_time, equal_nan=True)
        assert res.packing.shape == (2, sc.times.size, sc.layers + 1)
        assert np.all(res.packing == table["phi_0"])
    assert plain.packing is None


@pytest.mark.parametrize("v_plug", [0.5, 5e-4], ids=["exponential", "series"])
def test_a_constant_slip_follows_the_strain_solution_and_a_plug_keeps_its_packing(v_plug):
    """A plug moving at V over a rough plate A that carries no pressure (tilt 90: the
    weight loads the layers, none of it plate A) slips at V there for ever: phi_0 of
    that interface is phi_eq / (1 - (1 - phi_eq / phi_0) exp(-K phi_eq V t / d)) (the
    update is exact along the strain: tolerance 1e-12 relative, by the exponential at
    0.86 a step and by its series at 8.6e-4), while the interfaces inside the plug never
    slip and keep phi_0 bit for bit."""
    d, k, phi_0, phi_c = 1e-3, 3.0, 0.63, 0.57
    scene = channel(8, values([v_plug] * 8), width=d, density=1500.0, pressure=0.0,
                    tilt=90.0, plate_a="rough", plate_b="smooth",
                    run={"t_end": 2.0, "samples": 21, "dt": 1e-3},
                    packing={"phi_0": phi_0, "phi_c": phi_c, "dilatancy": k})
    sc, res = _run(scene)
    np.testing.assert_allclose(res.velocity[0], v_plug, rtol=1e-15)  # a plug, unforced
    assert np.all(res.velocity[0] == res.velocity[0, :, :1])
    exact = packing.along_strain(phi_0, phi_c, k, v_plug * sc.times / d)
    np.testing.assert_allclose(res.packing[0, :, 0], exact, rtol=1e-12, atol=0)
    assert exact[-1] < phi_c + 0.25 * (phi_0 - phi_c)  # relaxed most of the way
    assert np.all(res.packing[0, :, 1:8] == phi_0)  # inside the plug: never sheared
    assert np.all(res.packing[0, :, 8] == phi_0)  # the smooth plate has no friction


def _sliding_block_reference(scene, times):
    """One layer on a rough plate B, driven by g (tilt 0), its friction mu_d + K (phi -
    phi_c) over the packing it dilates: the two ODEs, solved by scipy to 1e-12."""
    sc = dvf.Scene.from_dict(scene)
    p = sc.packing
    m, d, load = sc.mass[0], sc.width, sc.pressure[1]
    mu_d = sc.mu_d[1]

    def rhs(_, y):
        v, phi = y
        return [sc.gz - (mu_d + p.dilatancy * (phi - p.phi_c)) * load / m,
                -phi * (abs(v) / d) * p.dilatancy * (phi - p.phi_c)]
    sol = solve_ivp(rhs, (0.0, times[-1]), [scene["profile"]["values"][0], p.phi_0[1]],
                    t_eval=times, rtol=1e-12, atol=1e-14, method="DOP853")
    return sol.y


def test_a_sliding_block_matches_an_independent_ode_solve_at_first_order():
    """A dense block (phi_0 > phi_c) sliding on a rough plate: its friction starts above
    the drive and softens as it dilates, so the block first slows and then speeds up.
    Against scipy's solve of the two ODEs: velocity and packing errors below 1e-3
    relative at dt = 1e-3 and halving with dt (first order: ratio 1.8-2.2)."""
    scene = {"layers": 1, "width": 0.01, "density": 1000.0, "pressure": 100.0,
             "mu_d": 0.95, "mu_s": 1.0, "plate_a": "smooth", "plate_b": "rough",
             "profile": values([1.0]),
             "packing": {"phi_0": 0.78, "phi_c": 0.58, "dilatancy": 0.35},
             "run": {"t_end": 0.3, "samples": 16}}
    errors = []
    for dt in (1e-3, 5e-4):
        sc, res = _run({**scene, "run": {**scene["run"], "dt": dt}})
        v_ref, phi_ref = _sliding_block_reference(scene, sc.times)
        assert v_ref.min() < v_ref[0] < v_ref[-1]  # it slows, then speeds up
        errors.append((np.abs(res.velocity[0, :, 0] - v_ref).max() / v_ref.max(),
                       np.abs(res.packing[0, :, 1] - phi_ref).max() / phi_ref.max()))
    (ev1, ep1), (ev2, ep2) = errors
    assert ev1 < 1e-3 and ep1 < 1e-3, errors
    assert 1.8 < ev1 / ev2 < 2.2 and 1.8 < ep1 / ep2 < 2.2, errors


def _incline(phi_0, k, a, profile, t_end, dt=1e-2, layers=30):
    return {"layers": layers, "width": 1e-3, "density": 1500.0, "pressure": 0.0,
            "mu_s": MU_S, "tilt": 65.0, "plate_a": "smooth", "plate_b": "rough",
            "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0},
            "packing": {"phi_0": phi_0, "phi_c": 0.6, "dilatancy": k, "a": a},
            "profile": profile, "run": {"t_end": t_end, "samples": 5, "dt": dt}}


def test_the_mu_of_i_incline_at_the_critical_packing_of_its_flow_is_e10():
    """The generalised E10: on a mu(I) incline (25 degrees) every interface slides at
    I_theta, so phi = phi_eq(I_theta) = phi_c - a I_theta leaves friction as without
    packing and the Bagnold profile is steady: started there it stays (velocities to
    1e-9, phi to 1e-9 relative: the Newton solve's tolerance); started from rest at
    phi_c (denser than the flow's critical packing, so stronger) it reaches the same flow
    and packing (1e-6 at 80 s)."""
    sc0 = dvf.Scene.from_dict(_incline(0.6, 0.0, 0.0, values([0.0] * 30), 1.0))
    i_theta, bagnold = theory.bagnold(sc0)
    a = 0.5
    phi_eq = 0.6 - a * i_theta
    steady = _incline(phi_eq, 1.0, a, values(bagnold), 20.0)
    sc, res = _run(steady)
    assert np.abs(res.velocity[0] - bagnold).max() / bagnold.max() < 1e-9
    np.testing.assert_allclose(res.packing[0, :, 1:], phi_eq, rtol=1e-9)
    assert np.all(res.packing[0, :, 0] == phi_eq)  # the free surface: no friction
    sc, res = _run(_incline(0.6, 1.0, a, values([0.0] * 30), 80.0))
    assert np.abs(res.velocity[0, -1] - bagnold).max() / bagnold.max() < 1e-6
    np.testing.assert_allclose(res.packing[0, -1, 1:], phi_eq, rtol=1e-6)
    early = res.velocity[0, 1].max()
    _, plain = _run({k: v for k, v in _incline(0.6, 0.0, 0.0, values([0.0] * 30), 80.0).items()
                     if k != "packing"})
    assert early < plain.velocity[0, 1].max()  # the dense start holds the flow back


def test_a_dense_start_localises_slip_where_it_began():
    """Strain softening: a dense uniform stack sheared between a moving block and a rough
    plate (a channel, no gravity) slips where the shear started, and the packing of the
    interfaces that slid falls towards phi_c while the rest keep phi_0 exactly."""
    n = 40
    v0 = [0.0] * (n - 1) + [1.0]
    scene = channel(n, values(v0), width=1e-3, density=1500.0, pressure=100.0, gravity=0.0,
                    mu_d=0.3, mu_s=0.4, plate_b="smooth",
                    run={"t_end": 0.05, "samples": 6, "dt": 1e-5},
                    packing={"phi_0": 0.62, "phi_c": 0.58, "dilatancy": 2.0})
    sc, res = _run(scene)
    phi = res.packing[0, -1]
    slid = phi != 0.62
    assert slid[n - 1] and phi[n - 1] < 0.62
    assert np.all(phi[slid] >= 0.58) and np.all(phi[slid] < 0.62)
    assert not slid[: n - 5].any()  # the stack below stays packed as it was


@pytest.mark.parametrize("table,key,problem", [
    ({"phi_0": 0.0, "phi_c": 0.58, "dilatancy": 1.0}, "packing.phi_0", "> 0"),
    ({"phi_0": 1.0, "phi_c": 0.58, "dilatancy": 1.0}, "packing.phi_0", "< 1"),
    ({"phi_0": [0.6] * 3, "phi_c": 0.58, "dilatancy": 1.0}, "packing.phi_0", "41 entries"),
    ({"phi_0": [0.6] * 40 + [1.5], "phi_c": 0.58, "dilatancy": 1.0}, "packing.phi_0[40]",
     "< 1"),
    ({"phi_0": 0.6, "phi_c": 1.2, "dilatancy": 1.0}, "packing.phi_c", "< 1"),
    ({"phi_0": 0.6, "phi_c": -0.1, "dilatancy": 1.0}, "packing.phi_c", "> 0"),
    ({"phi_0": 0.6, "phi_c": 0.58, "dilatancy": -1.0}, "packing.dilatancy", ">= 0"),
    ({"phi_0": 0.6, "phi_c": 0.58}, "packing.dilatancy", "required"),
    ({"phi_0": 0.6, "phi_c": 0.58, "dilatancy": 1.0, "a": 0.1}, "packing.a", "mu_of_i"),
    ({"phi_0": 0.6, "phi_c": 0.58, "dilatency": 1.0}, "packing.dilatency", "dilatancy"),
    ({"phi_0": 0.5, "phi_c": 0.58, "dilatancy": 5.0}, "packing.dilatancy", "negative"),
    ({"phi_0": "dense", "phi_c": 0.58, "dilatancy": 1.0}, "packing.phi_0", "number"),
])
def test_bad_packing_is_refused_naming_the_key(table, key, problem):
    """Every bad [packing] is an InputError for its key; 0.3 + 5 (0.5 - 0.58) < 0 is the
    friction going negative as a loose start compacts."""
    scene = channel(40, WHITE, run={"t_end": 1.0, "samples": 3}, packing=table)
    with pytest.raises(dvf.InputError, match=problem) as err:
        dvf.Scene.from_dict(scene)
    assert err.value.key == key


@pytest.mark.parametrize("solver", ["event", "regularized"])
def test_solvers_that_keep_their_coefficients_refuse_packing(solver):
    scene = channel(40, WHITE, run={"t_end": 1.0, "samples": 3, "solver": solver},
                    packing={"phi_0": 0.6, "phi_c": 0.58, "dilatancy": 1.0})
    with pytest.raises(dvf.InputError, match='run.solver = "stepping"') as err:
        dvf.Scene.from_dict(scene)
    assert err.value.key == "packing"


def test_a_flow_too_fast_for_phi_eq_stops_with_the_reason():
    """phi_eq = phi_c - a I must stay positive: a run whose inertial numbers take it to 0
    stops with a RunError naming the interface, the time and packing.a."""
    scene = _mu_of_i_channel(packing={"phi_0": 0.6, "phi_c": 0.6, "dilatancy": 1.0,
                                      "a": 1e6})
    with pytest.raises(dvf.RunError, match=r"phi_eq = phi_c - a I = .* <= 0 at interface .*"
                                           r"packing.a"):
        _run(scene)


def test_packing_datasets_pass_cf_and_record_the_law(tmp_path):
    """A run's dataset carries phi per interface at each output time (units 1), phi_0,
    phi_c and K; a sweep that keeps velocities carries it per member too."""
    scene = _mu_of_i_channel(packing={"phi_0": 0.62, "phi_c": 0.6, "dilatancy": 2.0,
                                      "a": 0.01})
    out = tmp_path / "r.nc"
    dvf.write_netcdf(dvf.simulate(scene), out)
    with xr.open_dataset(out) as ds:
        assert ds.packing.dims == ("t", "interface") and ds.packing.attrs["units"] == "1"
        assert float(ds.phi_c) == 0.6 and float(ds.dilatancy) == 2.0
        assert float(ds.phi_eq_slope) == 0.01 and np.all(ds.phi_0.values == 0.62)
        assert np.isfinite(ds.packing.values).all()
    assert_cf(out)
    from dvf.study import sweep as sweep_mod

    text = """[sweep]
name = "packed"
members = 3
seed = 1
[base]
layers = 30
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.4
[base.profile]
kind = "white"
mean = 1.0
[base.packing]
phi_0 = 0.62
phi_c = 0.58
dilatancy = 2.0
[base.run]
t_end = 0.01
samples = 4
dt = 1e-4
[grid]
"packing.dilatancy" = [0.0, 4.0]
layers = [20, 30]
[output]
velocity = true
"""
    (tmp_path / "s.toml").write_text(text)
    out = tmp_path / "s.nc"
    _, ds = sweep_mod.run_file(tmp_path / "s.toml", out, workers=1, keep_parts=False)
    assert ds.packing.dims == ("packing_dilatancy", "layers", "member", "t", "interface")
    at_zero = ds.packing.sel(packing_dilatancy=0.0, layers=30).values
    assert np.all(at_zero == 0.62)
    assert np.isnan(ds.packing.sel(layers=20).values[..., 21:]).all()  # beyond its interfaces
    assert (ds.packing.sel(packing_dilatancy=4.0, layers=30).values < 0.62).any()
    assert_cf(out)


def _dvf_run_one_line(tmp_path, text, exit_code):
    """``dvf run`` of the scene ``text``: it exits with ``exit_code``, says why in one line
    on stderr (returned) and writes nothing."""
    from click.testing import CliRunner

    from dvf.cli import main

    scene = tmp_path / "s.toml"
    scene.write_text(text)
    res = CliRunner().invoke(main, ["run", str(scene), "-o", str(tmp_path / "o.nc")])
    assert res.exit_code == exit_code
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    return lines[0]


def test_dvf_run_refuses_packing_with_the_event_solver_in_one_line(tmp_path):
    """Exit 2, one line naming the key, nothing written."""
    line = _dvf_run_one_line(
        tmp_path, 'layers = 10\nwidth = 0.001\ndensity = 1500.0\npressure = 100.0\n'
        'mu_d = 0.3\nmu_s = 0.5\n[packing]\nphi_0 = 0.62\nphi_c = 0.6\n'
        'dilatancy = 1.0\n[profile]\nkind = "white"\n[run]\nt_end = 1.0\n'
        'solver = "event"\n', 2)
    assert line.startswith("dvf: error: packing:"), line


def test_dvf_run_stopped_by_the_packing_says_why_in_one_line_and_writes_nothing(tmp_path):
    """The phi_eq <= 0 stop through dvf run: exit 1 (a run that failed), one line naming
    packing.a, no output."""
    line = _dvf_run_one_line(
        tmp_path, 'layers = 60\nwidth = 0.001\ndensity = 1500.0\npressure = 100.0\n'
        'mu_s = 0.5\n[friction]\nlaw = "mu_of_i"\nmu_2 = 0.8\ni_0 = 0.3\n'
        '[packing]\nphi_0 = 0.6\nphi_c = 0.6\ndilatancy = 1.0\na = 1e6\n'
        '[profile]\nkind = "white"\nmean = 1.0\namplitude = 0.5\nseed = 7\n'
        '[run]\nt_end = 0.05\nsamples = 6\ndt = 0.001\n', 1)
    assert line.startswith("dvf: run failed: ") and "packing.a" in line, line
