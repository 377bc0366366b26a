"""Rate-dependent friction mu(I) (docs/model.md, "Rate-dependent friction"): the
implicit step, the steady Bagnold flow of E10 and the three regimes of an incline."""

import math

import numpy as np
import pytest
import xarray as xr

import dvf
from dvf.solvers import stepping
from dvf.study import theory
from helpers import assert_cf

#: glass beads (Jop, Forterre and Pouliquen, Nature 441 (2006) 727)
MU_S, MU_2, I_0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279


def incline(theta, *, layers=40, profile=None, t_end=80.0, dt=1e-2, samples=9, **friction):
    """A free-surface incline of slope ``theta`` degrees from horizontal (tilt = 90 - theta)."""
    return {"layers": layers, "width": 1e-3, "density": 1500.0, "pressure": 0.0,
            "mu_s": MU_S, "tilt": 90.0 - theta, "plate_a": "smooth", "plate_b": "rough",
            "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0, **friction},
            "profile": profile or {"kind": "values", "values": [0.0] * layers},
            "run": {"t_end": t_end, "samples": samples, "dt": dt}}


def _incline_sweep(head, *, layers, profile, run, grid):
    """A sweep file over the glass-bead incline of :func:`incline` (tilt 65 degrees in
    base): ``head`` its [sweep] table, then the base's profile, run and the grid."""
    return f"""{head}
[base]
layers = {layers}
width = 0.001
density = 1500.0
pressure = 0.0
mu_s = {MU_S}
tilt = 65.0
plate_a = "smooth"
plate_b = "rough"
[base.friction]
law = "mu_of_i"
mu_2 = {MU_2}
i_0 = {I_0}
[base.profile]
{profile}
[base.run]
{run}
[grid]
{grid}
"""


def _run(table, members=1):
    sc = dvf.Scene.from_dict(table)
    return sc, stepping.solve(sc, sc.initial_velocities(members))


@pytest.mark.parametrize("profile", [None, {"kind": "white", "mean": 0.2, "amplitude": 0.05,
                                            "seed": 3}], ids=["from rest", "white noise"])
@pytest.mark.parametrize("dt", [1e-2, 1e-3])
def test_steady_flow_is_the_discrete_bagnold_profile(profile, dt):
    """E10: v_i = I_theta sqrt(d g cos theta) sum_(k=i..N) sqrt(k), whatever the start and
    the step (a steady state of the implicit step is one of the model). Tolerance 1e-9
    relative at t = 80 s (the approach is exponential, measured 1.5e-11 to 4e-11)."""
    sc, res = _run(incline(25.0, profile=profile, dt=dt))
    i_theta, v = theory.bagnold(sc)
    assert sc.solver == "stepping"  # the default solver of a mu(I) scene
    assert i_theta == pytest.approx(I_0 * (math.tan(math.radians(25)) - MU_S)
                                    / (MU_2 - math.tan(math.radians(25))), rel=1e-14)
    err = np.abs(res.velocity[0] - v).max(axis=1) / v.max()
    assert err[-1] < 1e-9, err
    assert np.all(np.diff(err[1:]) < 0)  # it approaches, never overshoots away
    # every interface slides at the same inertial number I_theta
    dv = -np.diff(np.r_[res.velocity[0, -1], 0.0])
    np.testing.assert_allclose(dv / np.sqrt(sc.pressure[1:] / sc.interface_density[1:]),
                               i_theta, rtol=1e-8)
    assert res.extras["solve_iterations_max"][0] <= 20


def test_three_regimes_of_the_incline():
    """tan(theta) < mu_s: any flow stops in finite time and stays exactly at rest;
    mu_s < tan(theta) < mu_2: steady (above); tan(theta) >= mu_2: the mean velocity
    accelerates at least at g cos(theta) (tan(theta) - mu_2) (mu(I) < mu_2 always)."""
    noise = {"kind": "white", "mean": 0.2, "amplitude": 0.05, "seed": 3}
    sc, res = _run(incline(18.0, profile=noise, t_end=20.0))
    assert theory.incline_regime(sc) == "arrest"
    assert res.convergence_time[0] < 2.0
    assert np.all(res.velocity[0, 1:] == 0.0)
    sc, res = _run(incline(35.0, profile=noise, t_end=20.0))
    assert theory.incline_regime(sc) == "accelerating" and theory.bagnold(sc) is None
    th = math.radians(35.0)
    least = 9.81 * math.cos(th) * (math.tan(th) - MU_2) * np.diff(sc.times)
    gain = np.diff(res.velocity[0].mean(axis=1))
    assert np.all(gain > least), (gain, least)
    assert theory.incline_regime(dvf.Scene.from_dict(incline(25.0))) == "steady"


def test_equal_coefficients_are_the_constant_law_bit_for_bit_and_huge_i0_tends_to_it():
    """mu_2 = mu_s everywhere is constant friction at mu_s: the same run as the constant
    law with mu_d = mu_s, bit for bit. As i_0 grows, mu(I) -> mu_s at any slip: the
    difference falls like 1/i_0 (measured 2.4e-2, 2.4e-4, 2.4e-6 at i_0 = 1e2, 1e4, 1e6)."""
    base = {"layers": 30, "width": 0.01, "density": 1.0, "pressure": 1.0, "mu_s": 0.5,
            "profile": {"kind": "white", "mean": 3.0, "seed": 2},
            "run": {"t_end": 2.0, "samples": 5, "solver": "stepping", "dt": 1e-3}}
    _, ref = _run(dict(base, mu_d=0.5))
    _, same = _run(dict(base, friction={"law": "mu_of_i", "mu_2": 0.5, "i_0": 0.3}))
    np.testing.assert_array_equal(same.velocity, ref.velocity)
    # ... and through it the exact solver, within the stepping solver's first-order
    # tolerance (stepping.SOLVER.tolerance, 2e-2; measured 6e-14 and 4e-14 on this channel)
    from dvf.solvers import event

    sc = dvf.Scene.from_dict(dict(base, mu_d=0.5))
    exact = event.solve(sc, sc.initial_velocities(1)).velocity
    gaps = []
    for dt in (2e-3, 1e-3):
        mui = dict(base, friction={"law": "mu_of_i", "mu_2": 0.5, "i_0": 0.3},
                   run=dict(base["run"], dt=dt))
        gaps.append(np.abs(_run(mui)[1].velocity - exact).max() / np.abs(exact).max())
    assert max(gaps) < stepping.SOLVER.tolerance, gaps
    errs = []
    for i_0 in (1e2, 1e4, 1e6):
        _, res = _run(dict(base, friction={"law": "mu_of_i", "mu_2": 0.8, "i_0": i_0}))
        errs.append(np.abs(res.velocity - ref.velocity).max() / np.abs(ref.velocity).max())
        assert res.extras["solve_iterations_max"][0] <= 20
    assert errs[0] < 0.1 and errs[1] < errs[0] / 30 and errs[2] < errs[1] / 30, errs


def _check_step(y, v, q, m, cs, c2, us, h, rough_a, rough_b):
    """The conditions that define one implicit step, checked from its output alone:
    each run of equal velocities (a cluster) takes the impulse of the forces at its two
    ends, every interface inside a cluster holds with a force within its static bound
    (to the solve tolerance), and every interface between two clusters slips at the
    rate its force drives. Tolerances are the solver's (``_mui.TOL`` of the velocity
    scale, the larger velocity of the two layers before and after the step, or its
    rounding floor), times 3, and at an interface between two clusters the slip may
    also move by the summed tolerances of their interfaces (the plugs' averaging)."""
    from dvf.solvers.stepping import _mui
    n = y.size
    size = np.maximum(np.abs(y), np.abs(v))
    scale = np.maximum(np.r_[0.0, size], np.r_[size, 0.0])
    slip = np.r_[v[0], np.diff(v), -v[-1]]
    aq = np.abs(q)
    with np.errstate(divide="ignore", invalid="ignore"):  # 0 / 0 where frictionless
        drive = np.where(aq <= cs, 0.0, us * (aq - cs) / (c2 - aq)) * np.sign(q)
        steep = np.where(aq <= cs, 0.0, us * (c2 - cs) / (c2 - aq) ** 2)
        # (within that error of the kink, the sliding side's slope)
        steep = np.where((aq <= cs) & (aq > cs - _mui.FORCE_ROUNDING * c2), us / (c2 - cs), steep)
    on = np.ones(n + 1, bool)
    on[0], on[-1] = rough_a, rough_b
    on &= c2 > cs  # frictionless where there is no pressure
    assert np.all(q[~on] == 0.0) and np.all(aq[on] < c2[on])
    # ... or, where the slip law is extremely steep, the slip of a force FORCE_ROUNDING
    # x mu_2 P from exact (k: the interface's diagonal of h D M^-1 D^T)
    k = h / np.r_[np.inf, m] + h / np.r_[m, np.inf]
    tol = 3 * (_mui.TOL * scale + _mui.FORCE_ROUNDING * c2 * (steep + k)) + 1e-300
    ends = np.flatnonzero(np.diff(v) != 0.0) + 1
    for a, b in zip(np.r_[0, ends], np.r_[ends, n]):  # layers a..b-1
        # (a cluster held at rest by a plate has its solved velocities, each within the
        # slip tolerance of its neighbour's, set to 0: up to N + 1 tolerances each)
        impulse = h * (q[b] - q[a])
        assert abs(np.sum(m[a:b] * (v[a:b] - y[a:b])) - impulse) <= \
            (n + 1) * tol[a:b + 1].max() * np.sum(m[a:b]) + \
            1e-12 * (np.sum(m[a:b] * np.abs(y[a:b])) + abs(impulse))
    held = on & (slip == 0.0)
    assert np.all(np.abs(drive[held]) <= tol[held])
    # a cluster's common velocity is its solved velocities' momentum-weighted mean, each
    # within the tolerance of its neighbour's: at an interface between two clusters the
    # slip may move by up to their interfaces' tolerances, summed
    starts = np.r_[0, ends]
    which = np.searchsorted(starts, np.arange(n), side="right") - 1  # cluster of each layer
    inner = np.r_[0.0, np.where(np.diff(v) == 0.0, tol[1:n], 0.0)]  # by the layer after it
    spread = np.bincount(which, weights=inner, minlength=starts.size)
    moved = np.zeros(n + 1)
    moved[:n] += spread[which]  # through the layer after interface j
    moved[1:] += spread[which]  # through the layer before it
    sliding = on & (slip != 0.0)
    assert np.all(np.abs(drive[sliding] - slip[sliding]) <= tol[sliding] + moved[sliding])
    return int(held.sum()), int(sliding.sum())


def _steps(table, count):
    """Step ``table``'s scene ``count`` times with the solver's own step
    (``_mui.mui_advance``), checking each that was solved whole (:func:`_check_step`);
    yields how it was solved (0: first solve, 1: from the constant-friction forces, 2:
    in substeps) and the interfaces checked, stuck and slipping."""
    from dvf.solvers.stepping import _mui
    from dvf.solvers.stepping._tv import tv_work
    sc = dvf.Scene.from_dict(table)
    n, h = sc.layers, table["run"]["dt"]
    both = (sc.plate_a == "rough", sc.plate_b == "rough")
    m = np.asarray(sc.mass, float)
    cs, c2 = sc.mu_s * sc.pressure, sc.mu_2 * sc.pressure
    us = np.asarray(sc.slip_scale, float)
    v = sc.initial_velocities(1)[0].copy()
    q = np.zeros(n + 1)
    work, segs = np.empty((_mui.N_WORK, n + 2)), np.empty((4, n + 2), np.int64)
    y, keep_v, keep_q, lam = np.empty(n), np.empty(n), np.empty(n + 1), np.empty(n + 1)
    spent = np.zeros(3, np.int64)
    for _ in range(count):
        assert _mui.mui_advance(v, sc.gz, (m, (cs, c2, us), h), both, q, y, (work, segs),
                                (lam, tv_work(n)), (keep_v, keep_q), spent)
        checked = (0, 0) if spent[1] == 2 else _check_step(y, v, q, m, cs, c2, us, h, *both)
        yield int(spent[1]), checked


def _solved_whole_at_first(table, count):
    """Every one of ``count`` steps of ``table`` solved by the first solve (no retry),
    each meeting the step's conditions, with stuck and slipping interfaces both among
    those checked."""
    done = list(_steps(table, count))
    assert all(how == 0 for how, _ in done)  # these need no retry
    assert sum(a for _, (a, b) in done) > 0 and sum(b for _, (a, b) in done) > 0


def test_a_step_meets_its_defining_conditions_wherever_plugs_stick_and_slip():
    """Steps of a white-noise channel (plugs form, stick and break: the hard case of the
    block Newton solve) and of an incline from rest, each checked against the conditions
    of the step itself, computed from its output (:func:`_check_step`)."""
    channel = {"layers": 3000, "width": 1e-3, "density": 1500.0, "pressure": 100.0,
               "mu_s": 0.5, "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
               "profile": {"kind": "white", "mean": 1.0, "amplitude": 0.1, "seed": 1},
               "run": {"t_end": 1.0, "samples": 2, "dt": 1e-3}}
    for table in (channel, incline(25.0, layers=3000)):
        _solved_whole_at_first(table, 30)


def test_a_step_that_does_not_solve_is_retried_and_then_meets_its_conditions():
    """A scene from a random search over steep slip laws (mu_2 within 2.2e-5 of mu_s and
    i_0 of 345: mu(I) within 1e-7 of mu_s at an inertial number of 1) with steps that the
    Newton solve from its first start does not finish, even putting forces on their
    bounds (:func:`_mui._snap`): they are solved from the constant-friction step's forces
    at mu_s (near the solution where mu(I) is close to mu_s) and then meet the step's
    conditions. Every step solved whole is checked; the run records its retries and the
    iterations of the failed attempt."""
    incline = {"layers": 75, "width": 0.011557366732965788, "density": 2.4151710633803267,
               "pressure": 0.0, "mu_s": 0.499208971693725,
               "friction": {"law": "mu_of_i", "mu_2": 0.4992313109889641,
                            "i_0": 344.5780075177959},
               "profile": {"kind": "white", "mean": 2.5098680943141143,
                           "amplitude": 0.36584431911688475, "seed": 1069751231},
               "plate_a": "smooth", "plate_b": "rough", "tilt": 76.74843618903428,
               "run": {"t_end": 0.002, "samples": 3, "dt": 0.0005454448542246616}}
    done = list(_steps(incline, 4))  # the run's steps
    assert 1 in [how for how, _ in done]
    res = stepping.solve(dvf.Scene.from_dict(incline),
                         dvf.Scene.from_dict(incline).initial_velocities(1))
    assert res.extras["solve_retries"][0] >= 1
    assert res.extras["solve_iterations_max"][0] > stepping.MAX_ITER


def test_two_forces_at_their_bounds_that_trade_a_residual_are_put_on_them():
    """Where the slip law is steep and the step short, two neighbouring forces just past
    their static bounds can trade a residual for ever (docs/model.md, "When a step does
    not solve"): the solve then puts them on their bounds (:func:`_mui._snap`). Two
    scenes of a random search that needed the constant-friction start and substeps
    before are now solved whole, every step meeting its conditions; a steep channel of
    1000 layers at dt = 10 us, whose Newton solve cycled at the kinks and took five
    retries and 962 iterations in a step before, takes no retry and at most
    MAX_ITER + SNAP_ITER iterations."""
    from dvf.solvers.stepping import _mui

    channel = {"layers": 36, "width": 0.011731009698796004, "density": 926.1585298295538,
               "pressure": 15.983697215613534, "mu_s": 0.134076,
               "friction": {"law": "mu_of_i", "mu_2": 0.158237, "i_0": 1656.6532912565954},
               "profile": {"kind": "white", "mean": 0.30699653123443044,
                           "amplitude": 0.013631877682345202, "seed": 425335},
               "plate_a": "rough", "plate_b": "rough", "tilt": 90.0,
               "run": {"t_end": 0.2, "samples": 3, "dt": 0.001603795109761005}}
    slope = {"layers": 68, "width": 0.00459313, "density": 2.71833, "pressure": 0.0,
             "mu_s": 0.115128, "friction": {"law": "mu_of_i", "mu_2": 0.117148, "i_0": 3025.55},
             "profile": {"kind": "white", "mean": 0.68896, "amplitude": 0.0133332,
                         "seed": 438911},
             "plate_a": "smooth", "plate_b": "rough", "tilt": 72.7148,
             "run": {"t_end": 0.2, "samples": 3, "dt": 0.00203226}}
    for table in (channel, slope):
        _solved_whole_at_first(table, 60)
    steep = {"layers": 1000, "width": 1e-3, "density": 1500.0, "pressure": 100.0,
             "mu_s": 0.5, "friction": {"law": "mu_of_i", "mu_2": 0.52, "i_0": 100.0},
             "profile": {"kind": "white", "mean": 1.0, "amplitude": 0.1, "seed": 2},
             "run": {"t_end": 0.01, "samples": 3, "dt": 1e-5}}
    sc = dvf.Scene.from_dict(steep)
    res = stepping.solve(sc, sc.initial_velocities(1), velocity=False)
    assert res.extras["solve_retries"][0] == 0
    assert stepping.MAX_ITER < res.extras["solve_iterations_max"][0] \
        <= stepping.MAX_ITER + _mui.SNAP_ITER


def test_plugs_are_exact_and_the_run_is_deterministic():
    """Stuck interfaces carry exactly equal velocities (the observables count plugs by
    equality), in a channel where a plug forms; two runs are bit-identical."""
    table = {"layers": 40, "width": 0.01, "density": 1.0, "pressure": 1.0, "mu_s": 0.5,
             "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 3.0},
             "profile": {"kind": "white", "mean": 3.0, "seed": 2},
             "run": {"t_end": 0.5, "samples": 6, "dt": 1e-3}}
    _, a = _run(table, members=2)
    _, b = _run(table, members=2)
    np.testing.assert_array_equal(a.velocity, b.velocity)
    v = a.velocity[0, -1]
    clusters = a.observables["cluster_count"][0, -1]
    assert 1 < clusters < 40 and a.observables["plug_count"][0, -1] >= 1
    assert np.sum(np.diff(v) == 0.0) == 40 - clusters


def test_dataset_of_a_mu_of_i_run(tmp_path):
    """mu_2 and i_0 instead of mu_d; the Newton iterations and retries recorded;
    CF-compliant."""
    ds = dvf.simulate(incline(25.0, t_end=5.0, samples=6))
    assert "mu_d" not in ds and {"mu_2", "i_0"} <= set(ds.variables)
    assert ds.attrs["friction_law"] == "mu_of_i" and ds.attrs["solver"] == "stepping"
    assert 0 < ds.attrs["solve_iterations_max"] <= ds.attrs["solve_iterations"]
    assert ds.attrs["solve_retries"] == 0
    dvf.write_netcdf(ds, tmp_path / "mui.nc")
    assert_cf(tmp_path / "mui.nc")
    with xr.open_dataset(tmp_path / "mui.nc") as back:
        assert float(back.mu_2.isel(interface=-1)) == pytest.approx(MU_2)


@pytest.mark.parametrize("change,key", [
    ({"friction": {"law": "mu_of_i", "mu_2": 0.3, "i_0": 0.3}}, "friction.mu_2"),
    ({"friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.0}}, "friction.i_0"),
    ({"friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 1e9}}, "friction.i_0"),
    ({"friction": {"law": "mu_of_i", "mu_2": 0.8}}, "friction.i_0"),
    ({"friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3, "mu_3": 1}}, "friction.mu_3"),
    ({"friction": {"law": "mu_of_i", "mu_2": [0.8] * 10 + [0.5], "i_0": 0.3}},
     "friction.mu_2[10]"),
    ({"friction": {"law": "rate"}}, "friction.law"),
    ({"friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3}, "mu_d": 0.3}, "mu_d"),
    ({"friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
      "run": {"t_end": 1.0, "solver": "event"}}, "run.solver"),
    ({"friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
      "run": {"t_end": 1.0, "solver": "regularized"}}, "run.solver"),
])
def test_bad_friction_tables_are_refused_naming_the_key(change, key):
    table = {"layers": 10, "width": 0.01, "density": 1.0, "pressure": 1.0, "mu_s": 0.5,
             "profile": {"kind": "white", "mean": 3.0}, "run": {"t_end": 1.0}}
    table.update(change)
    with pytest.raises(dvf.InputError) as err:
        dvf.Scene.from_dict(table)
    assert err.value.key == key, err.value


def _relaxation(theta, layers, dt):
    """The measured relaxation time (s) of a run from rest, and E11's rate."""
    from dvf.study import verdicts

    rate = theory.relaxation_rate(dvf.Scene.from_dict(incline(theta, layers=layers)))
    sc, res = _run(incline(theta, layers=layers, t_end=25.0 / rate, samples=201, dt=dt))
    expect = theory.bagnold(sc)[1]
    return verdicts.relaxation_times(np.asarray(sc.times), res.velocity, expect)[0], rate


def test_relaxation_to_the_steady_flow_is_e11():
    """E11: near E10 the flow relaxes at the smallest eigenvalue of its linearisation.
    (a) That time tends to the continuum's closed form at first order in 1/N (the
    relative difference falls by 4 +- 0.4 when N grows by 4; measured 7.8e-2, 1.9e-2,
    4.7e-3, 1.2e-3 at N = 10, 40, 160, 640). (b) The stepping solver's relaxation matches
    E11 under implicit Euler steps, dt / ln(1 + dt rate), to 1e-3 (measured 2e-4).
    (c) It converges to E11's dt -> 0 limit at first order: the difference halves with
    dt (ratio 2 +- 0.25) and is dt / 2 to 10%."""
    diffs = []
    for n in (10, 40, 160, 640):
        sc = dvf.Scene.from_dict(incline(25.0, layers=n))
        diffs.append(1.0 / theory.relaxation_rate(sc) / theory.relaxation_continuum(sc) - 1)
    assert all(3.6 < a / b < 4.4 for a, b in zip(diffs, diffs[1:])), diffs
    for theta in (23.0, 28.0):
        tau, rate = _relaxation(theta, 20, 1e-2)
        assert abs(tau / theory.relaxation_time_implicit(rate, 1e-2) - 1) < 1e-3
    (coarse, rate), (fine, _) = _relaxation(25.0, 20, 0.08), _relaxation(25.0, 20, 0.04)
    assert 1.75 < (coarse - 1 / rate) / (fine - 1 / rate) < 2.25
    assert abs((fine - 1 / rate) / 0.02 - 1) < 0.1


def test_fit_of_an_incline_sweep_gives_regimes_and_the_bagnold_profile(tmp_path, client):
    """dvf fit on a mu(I) incline sweep over the slope: the regime at each slope beside
    its prediction, and in the steady regime the surface velocity, the profile error
    against E10 and the exponent against depth beside the same fit of the exact profile."""
    from dvf.study import fit, verdicts
    from dvf.study.report import tables
    from dvf.study import sweep as sweep_mod

    text = _incline_sweep("""
[sweep]
name = "mui"
members = 2
seed = 1""", layers=20, profile='kind = "white"\nmean = 0.1\namplitude = 0.02',
                          run="t_end = 60.0\nsamples = 31\ndt = 0.02",
                          grid="tilt = [72.0, 67.0, 65.0, 50.0]\n[output]\nvelocity = true")
    (tmp_path / "mui.toml").write_text(text)
    sw = sweep_mod.load_sweep(tmp_path / "mui.toml")
    out, failures = sweep_mod.run(sw, tmp_path / "mui.nc", client=client, history="test")
    assert not failures
    with xr.open_dataset(out) as ds:
        ds.load()
    f = fit.fit_dataset(ds)
    assert f.flow_regime.values.tolist() == ["arrest", "steady", "steady", "accelerating"]
    assert f.flow_regime_predicted.values.tolist() == f.flow_regime.values.tolist()
    steady = f.sel(tilt=[67.0, 65.0])
    np.testing.assert_allclose(steady.surface_velocity, steady.surface_velocity_predicted,
                               rtol=1e-6)
    assert (steady.profile_error < 1e-6).all()
    np.testing.assert_allclose(steady.profile_exponent, steady.profile_exponent_predicted,
                               rtol=1e-6)
    assert 1.3 < float(steady.profile_exponent_predicted[0]) < 1.5  # discrete, N = 20
    assert float(f.convergence_time_median.sel(tilt=72.0)) < 1.0  # the arrest time
    # the relaxation to E10 beside E11 at the run's dt (E11's own test is above)
    np.testing.assert_allclose(steady.relaxation_time, steady.relaxation_time_predicted_dt,
                               rtol=verdicts.RELAX_TOL)
    assert (steady.relaxation_time_consistent == 1).all()
    dvf.write_netcdf(f, tmp_path / "mui.fits.nc")
    assert_cf(tmp_path / "mui.fits.nc")
    # the report draws the steady profiles beside E10
    path = dvf.write_report(ds, f, tmp_path / "rep", echo=lambda line: None)
    assert "## Steady mu(I) flow" in path.read_text()
    assert (path.parent / "profile.png").read_bytes()[:4] == b"\x89PNG"
    # ... and the three regimes in one figure
    assert "## The three regimes of a mu(I) incline" in path.read_text()
    assert (path.parent / "regimes.png").read_bytes()[:4] == b"\x89PNG"
    # the CLI's table is the flow table: theta, the regime beside its prediction, E10, E11
    table = tables.format_table(f)
    assert table.splitlines()[0].split()[:3] == ["tilt", "theta", "regime"]
    assert max(len(line) for line in table.splitlines()) <= tables.TABLE_WIDTH
    assert "steady        steady" in table and "E11 at dt" in table
    # no bare NaN: beta and the median T say why they are missing, in the fits and the table
    growth = theory.growth_reason(sw.scene(0))
    assert growth.startswith("a mu(I) incline") and (f.beta_reason == growth).all()
    reasons = f.convergence_time_reason.values.tolist()
    assert reasons[0] == "" and np.isfinite(float(f.convergence_time_median[0]))
    assert reasons[1] == reasons[2] and "predicted steady" in reasons[1]
    assert "predicted accelerating" in reasons[3]
    flat = " ".join(line.strip() for line in table.splitlines())  # the notes are wrapped
    assert f"no growth fit at 4 of 4 point(s): {growth}" in flat
    assert "no median T at 2 of 4 point(s): the flow is predicted steady" in flat
    # the largest inertial number of each point is its members' largest
    np.testing.assert_array_equal(f.max_inertial_number, ds.max_inertial_number.max("member"))
    flagged = f.max_inertial_number.values > 0.5
    assert flagged[-1] and ((f.inertial_number_note != "").values == flagged).all()
    # the report leaves plug growth out with one line saying why, and tabulates the flow
    text = path.read_text()
    assert "## Plug growth" not in text and not (path.parent / "growth.png").exists()
    assert text.count(f"Plug growth is left out: {growth}.") == 1
    assert "| tilt | theta (deg) | regime | predicted |" in text and "| beta |" not in text
    assert "the flow is predicted accelerating" in text


def test_friction_keys_sweep_like_any_scene_key(tmp_path):
    """A grid over friction.i_0 and friction.mu_2: every point's scene has its values, and
    the dataset dimensions are identifiers (friction_i_0)."""
    from dvf import store
    from dvf.study import sweep as sweep_mod

    (tmp_path / "s.toml").write_text(_incline_sweep(
        "[sweep]\nmembers = 1", layers=10, profile='kind = "values"\nvalues = ' + str([0.0] * 10),
        run="t_end = 1.0", grid='"friction.i_0" = [0.1, 0.3]\n"friction.mu_2" = [0.5, 0.7]'))
    sw = sweep_mod.load_sweep(tmp_path / "s.toml")
    assert sw.dims == ["friction_i_0", "friction_mu_2"] and store.dim_name("friction.i_0") == \
        "friction_i_0"
    for p, (i_0, mu_2) in enumerate(sw.points()):
        sc = sw.scene(p)
        assert sc.friction == "mu_of_i" and sc.solver == "stepping"
        assert sc.i_0[-1] == i_0 and sc.mu_2[-1] == mu_2


def _direction_by_lapack(a, b, system, q, f, v, work):
    """The Newton direction of :func:`dvf.solvers.stepping._mui._direction` on interfaces
    ``a..b``, from its definition (docs/model.md, "Rate-dependent friction"): the
    tridiagonal Hessian block ``diag(g') + h D M^-1 D^T`` (the others frozen) solved by
    LAPACK's banded solver, each step cut to the box, and the descent test, slope and
    bound on E's change at step length 1 written out term by term."""
    from scipy.linalg import solve_banded

    from dvf.solvers.stepping import _mui

    m, (cs, c2, us), h = system
    n = v.shape[0]
    active, kk, other, hm = work[0], work[1], work[11], work[13]
    idx = np.arange(a, b + 1)
    diag, off, rhs = np.ones(idx.size), np.zeros(idx.size), np.zeros(idx.size)
    for i, j in enumerate(idx):
        if active[j]:
            aq = abs(q[j])
            gp = us[j] * (c2[j] - cs[j]) / (c2[j] - aq) ** 2 if aq > cs[j] else 0.0
            if other[j]:
                gp = 0.0 if aq > cs[j] else us[j] / (c2[j] - cs[j])
            diag[i] = max(gp, 1e-12 * kk[j]) + kk[j]
            rhs[i] = -f[j]
            off[i] = -hm[j - 1] if i > 0 and active[j - 1] else 0.0
    x = solve_banded((1, 1), np.array([np.r_[0.0, off[1:]], diag, np.r_[off[1:], 0.0]]), rhs)
    cut = x.copy()
    for i, j in enumerate(idx):
        lim = abs(q[j]) + _mui.BOX_STEP * (c2[j] - abs(q[j]))
        if active[j] and abs(q[j] + x[i]) > lim:
            cut[i] = math.copysign(lim, q[j] + x[i]) - q[j]
    if f[idx] @ cut >= 0.0:  # the cut step does not descend: the uncut one, no bound
        return x, f[idx] @ x, np.inf
    bound = 0.0
    for i, j in enumerate(idx):
        if active[j]:
            new = abs(q[j] + cut[i])
            bound += us[j] * max(new - cs[j], 0.0) / (c2[j] - new) * (new - abs(q[j]))
    step = np.zeros(n + 1)
    step[idx] = cut
    for i in range(max(a - 1, 0), min(b, n - 1) + 1):  # layer i, between i and i + 1
        dd = step[i + 1] - step[i]
        bound += dd * (v[i] + 0.5 * hm[i] * dd)
    return cut, f[idx] @ cut, bound


def test_the_newton_direction_is_the_banded_solve_of_its_system():
    """dvf.solvers.stepping._mui._direction against :func:`_direction_by_lapack` on 120
    random blocks (3 to 300 interfaces, forces anywhere in the box, some interfaces
    without rate friction, plates rough or smooth, some interfaces taking the other
    side's slope as in a rescue): the direction within 1e-10 of its largest component,
    its slope within 1e-9, the bound within 1e-9 of the sum of its terms' sizes, and
    the same choice between the cut and the uncut step."""
    from dvf.solvers.stepping import _mui

    rng = np.random.default_rng(7)
    cut_taken = uncut_taken = 0
    for trial in range(120):
        n = int(rng.integers(5, 320))
        m = rng.uniform(0.5, 2.0, n)
        cs = rng.uniform(0.4, 0.6, n + 1)
        c2 = cs + rng.uniform(0.01, 0.5, n + 1)
        if trial % 3 == 0:
            plain = rng.integers(0, n + 1, n // 10 + 1)
            c2[plain] = cs[plain]  # constant friction there: no unknown
        us = rng.uniform(0.1, 10.0, n + 1)
        system = (m, (cs, c2, us), 10.0 ** rng.uniform(-4, -1))
        work = np.zeros((_mui.N_WORK, n + 2))
        y = rng.normal(0.0, 1.0, n)
        q = rng.uniform(-1.0, 1.0, n + 1) * c2 * 0.99
        _mui._setup(y, system, (bool(trial % 2), trial % 4 < 2), q, work)
        if trial % 5 == 0:
            work[11, rng.integers(0, n + 1, n // 8 + 1)] = 1.0
        v, sv = np.zeros(n), np.zeros(n + 2)
        f = work[10]
        _mui._residual(q, y, system, (work[0], work[13], work[1], work[14]), v, sv, f,
                       np.int64(0), np.int64(n))
        a = int(rng.integers(0, n - 2))
        b = int(rng.integers(a + 2, min(a + 300, n) + 1))
        want, slope_want, bound_want = _direction_by_lapack(a, b, system, q, f, v, work)
        slope, bound = _mui._direction(np.int64(a), np.int64(b), system, work[0], q, f, v,
                                       work)
        got = work[3, a:b + 1]
        assert np.abs(got - want).max() <= 1e-10 * max(np.abs(want).max(), 1e-300), trial
        assert abs(slope - slope_want) <= 1e-9 * abs(f[a:b + 1] @ np.abs(want)), trial
        if np.isinf(bound_want):
            uncut_taken += 1
            assert np.isinf(bound), trial
        else:
            cut_taken += 1
            assert abs(bound - bound_want) <= 1e-9 * (abs(bound_want) + abs(slope_want)), trial
    assert cut_taken >= 40 and uncut_taken >= 1, (cut_taken, uncut_taken)


def _step_arrays(sc, h):
    n = sc.layers
    from dvf.solvers.stepping import _mui, _plugs
    from dvf.solvers.stepping._tv import tv_work

    system = (np.ascontiguousarray(sc.mass, dtype=float),
              (sc.mu_s * sc.pressure, sc.mu_2 * sc.pressure,
               np.asarray(sc.slip_scale, dtype=float)), h)
    plates = (sc.plate_a == "rough", sc.plate_b == "rough")
    work = ((np.empty((_mui.N_WORK, n + 2)), np.empty((4, n + 2), np.int64)),
            (np.empty(n + 1), tv_work(n)), (np.empty(n), np.empty(n + 1)))
    red = _plugs.plug_work(n, np.zeros(3, np.int64))
    return system, plates, work, red


@pytest.mark.parametrize("table", [
    {"layers": 400, "width": 1e-3, "density": 1500.0, "pressure": 100.0, "mu_s": 0.5,
     "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
     "profile": {"kind": "white", "mean": 1.0, "amplitude": 0.1, "seed": 1}},
    {**incline(25.0, layers=60), "profile": {"kind": "values", "values": [0.0] * 60}}],
    ids=["white-noise channel", "incline from rest"])
def test_a_step_on_the_chain_of_plugs_is_the_whole_step(table):
    """dvf.solvers.stepping._plugs: a step solved on its plugs collapsed to one layer each
    (where they hold; with the plugs that break opened into their layers, or whole) is
    the whole step's solution: the same velocities within the solve's tolerance (1e-9 of
    the largest speed) at every one of 60 steps from the same state, and at least half
    the steps of the white-noise channel solved with fewer interfaces iterated. Among
    them at least 20 steps where a plug breaks on the first chain (found here by solving
    that chain apart, :func:`_breaks_on_the_chain`), at least 3 in 4 of which settle on
    a later chain, with the plugs that broke opened, not on the whole step."""
    from dvf.solvers.stepping import _mui, _plugs

    h = 1e-3
    sc = dvf.Scene.from_dict({**table, "run": {"t_end": 0.06, "samples": 2, "dt": h}})
    system, plates, (scratch, prox, keep), red = _step_arrays(sc, h)
    v = sc.initial_velocities(1)[0].copy()
    q = np.zeros(sc.layers + 1)
    y = np.empty(sc.layers)
    a, b = np.zeros(3, np.int64), np.zeros(3, np.int64)
    fewer = 0
    broken = []  # where a plug broke on the first chain: the chains the step took
    for _ in range(60):
        breaks = _breaks_on_the_chain(sc, system, plates, v, q)
        v_whole, q_whole = v.copy(), q.copy()
        assert _mui.mui_advance(v_whole, sc.gz, system, plates, q_whole, y, scratch, prox,
                                keep, a)
        assert _plugs.mui_collapsed(v, sc.gz, system, plates, q, y, scratch, prox, keep, b,
                                    red)
        scale = max(np.abs(v_whole).max(), 1e-300)
        assert np.abs(v - v_whole).max() <= 1e-9 * scale
        fewer += b[2] < a[2]
        if breaks:
            broken.append(red[-1][2])  # the chains it was solved on (0: whole)
        v, q = v_whole, q_whole  # both go on from the whole step's state
    if table["profile"]["kind"] == "white":
        assert fewer >= 30, fewer
        settled = [c >= 2 for c in broken]
        assert len(broken) >= 20 and sum(settled) >= 0.75 * len(broken), broken


def test_a_plug_that_creeps_at_its_edges_is_cut_there_and_the_whole_step_agrees():
    """dvf.solvers.stepping._plugs: plugs that meet creeping neighbours (every rebuilt
    force inside a hair over its bound) are cut near their edges, not opened, and the
    step still is the whole step's solution. On a white-noise channel (2000 layers, 300
    steps, each from the whole step's state): the same velocities within 1e-9 of the
    largest speed at every step; at least 50 steps with a creeping plug on the first
    chain, every one of them settled on a later chain (none solved whole), with fewer
    interfaces iterated than the whole step in at least 95% of them and under half as
    many in all (measured: 96 of 97, and 0.33; the whole step's warm start makes a few
    of its steps cheaper than the chains'). The whole step's forces bear out the cut's
    depth: beside each edge of a creeping plug of 10 layers or more, the force's excess
    over mu_s P falls by the factor r of ``_plugs._depth`` (``r + 1/r = 2 + kappa``) a
    layer, within 1%. That excess drives slips of a few times the solve's tolerance, so
    it is read from the whole step's forces polished far inside it (:func:`_polished`)."""
    from dvf.solvers.stepping import _mui, _plugs

    h, n = 1e-3, 2000
    sc = dvf.Scene.from_dict({
        "layers": n, "width": 1e-3, "density": 1.0, "pressure": 1.0, "mu_s": 0.5,
        "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
        "profile": {"kind": "white", "mean": 3.0, "seed": 1},
        "run": {"t_end": 0.3, "samples": 2, "dt": h}})
    system, plates, (scratch, prox, keep), red = _step_arrays(sc, h)
    m, (cs, c2, us), _ = system
    cs, c2, us = (np.broadcast_to(x, n + 1) for x in (cs, c2, us))
    v = sc.initial_velocities(1)[0].copy()
    q = np.zeros(n + 1)
    y = np.empty(n)
    a, b = np.zeros(3, np.int64), np.zeros(3, np.int64)
    creeping, ratios = [], []
    for _ in range(300):
        found = _first_chain(sc, system, plates, v, q) or []
        v_whole, q_whole, free = v.copy(), q.copy(), v + h * sc.gz
        assert _mui.mui_advance(v_whole, sc.gz, system, plates, q_whole, y, scratch, prox,
                                keep, a)
        assert _plugs.mui_collapsed(v, sc.gz, system, plates, q, y, scratch, prox, keep, b,
                                    red)
        assert np.abs(v - v_whole).max() <= 1e-9 * np.abs(v_whole).max()
        plugs = [(lo, hi) for kind, lo, hi in found if kind == "creep"]
        if plugs:
            creeping.append((red[-1][2], b[2], a[2]))
        if any(hi - lo >= 10 for lo, hi in plugs):
            q_ref = _polished(free, q_whole, m, cs, c2, us, h)
        for lo, hi in plugs:
            if hi - lo >= 10:
                excess = np.abs(q_ref[lo:hi + 1]) - cs[lo:hi + 1]
                kappa = us[lo + 1] / (c2[lo + 1] - cs[lo + 1]) * m[lo] / h
                r = 1 + kappa / 2 - np.sqrt(kappa * (1 + kappa / 4))
                ratios += [excess[1] / excess[0] / r, excess[-2] / excess[-1] / r]
        v, q = v_whole, q_whole
    assert len(creeping) >= 50, len(creeping)
    chains, collapsed, whole = np.array(creeping).T
    assert np.all(chains >= 2), creeping
    assert np.mean(collapsed < whole) >= 0.95 and collapsed.sum() < 0.5 * whole.sum(), creeping
    assert len(ratios) >= 50 and np.all(np.abs(np.array(ratios) - 1) <= 0.01), ratios


def test_a_plug_over_its_bound_by_a_hair_on_a_later_chain_holds_as_the_whole_step_finds():
    """dvf.solvers.stepping._plugs.HAIR: on a later chain, a plug whose rebuilt forces
    inside drive slips of at most HAIR times the tolerance holds (the chain's boundary
    forces are solved to the tolerance, and the forces inside inherit that error); the
    whole step finds such plugs rigid too. On the progress_eta channel at 2000 layers,
    400 steps, each from the whole step's state: no step needs a third chain (the
    build before needed one in 16 steps, each for such a plug opened and formed again);
    every step within 1e-9 of the whole step's velocities, and the same plugs (the same
    layers with equal velocities) as the whole step in at least 390 steps (395 in both
    builds)."""
    from dvf.solvers.stepping import _mui, _plugs

    h, n, steps = 1e-3, 2000, 400
    sc = dvf.Scene.from_dict({
        "layers": n, "width": 1e-3, "density": 1.0, "pressure": 1.0, "mu_s": 0.5,
        "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
        "profile": {"kind": "white", "mean": 3.0},
        "run": {"t_end": steps * h, "samples": 2, "dt": h}})
    system, plates, (scratch, prox, keep), red = _step_arrays(sc, h)
    v = sc.initial_velocities(1)[0].copy()
    q = np.zeros(n + 1)
    y = np.empty(n)
    spent = np.zeros(3, np.int64)
    chains, same = np.zeros(_plugs.ROUNDS + 1, int), 0
    for _ in range(steps):
        v_whole, q_whole = v.copy(), q.copy()
        assert _mui.mui_advance(v_whole, sc.gz, system, plates, q_whole, y, scratch, prox,
                                keep, spent)
        assert _plugs.mui_collapsed(v, sc.gz, system, plates, q, y, scratch, prox, keep,
                                    spent, red)
        chains[red[-1][2]] += 1
        assert np.abs(v - v_whole).max() <= 1e-9 * np.abs(v_whole).max()
        same += np.array_equal(np.diff(v) != 0, np.diff(v_whole) != 0)
        v, q = v_whole, q_whole
    assert chains[1] + chains[2] >= 300 and chains[3:].sum() == 0, chains
    assert same >= 390, same


@pytest.mark.parametrize("kappa", [1e-12, 1e-4, 0.3, 1.0, 7.0, 1e4, 1e12])
def test_the_depth_a_creeping_plug_is_cut_at_is_where_its_creep_decays_below_tolerance(
        kappa):
    """dvf.solvers.stepping._plugs._depth: ``1 + ceil(ln(worst) / ln(1/r))`` with ``r``
    the smaller root of ``r^2 - (2 + kappa) r + 1`` (found here apart: the quadratic
    formula in long double where the root is near 1, numpy's polynomial roots
    elsewhere), for slips 1.5, 3 and 90 times the tolerance; 1 where ``kappa`` is past
    float range, and more than any stack where ``r`` is 1 (``kappa`` = 0)."""
    from dvf.solvers.stepping._plugs import _depth

    m, u, cs, c2, h = 2.0, kappa, 0.5, 1.5, 2.0  # kappa = u / (c2 - cs) * m / h
    if kappa < 1:
        k = np.longdouble(kappa)
        r = (2 + k - np.sqrt(k * (4 + k))) / 2
    else:
        r = np.longdouble(min(np.roots([1.0, -(2.0 + kappa), 1.0]).real))
    for worst in (1.5, 3.0, 90.0):
        want = 1 + np.ceil(np.log(worst) / -np.log(np.longdouble(r)))
        assert _depth(worst, m, u, cs, c2, h) == int(want)
    assert _depth(3.0, m, 1e300, cs, c2, h) == 1
    assert _depth(3.0, m, 0.0, cs, c2, h) > 2 ** 60


def _breaks_on_the_chain(sc, system, plates, v, q):
    """Whether some plug of the state ``(v, q)`` does not hold when the step is solved on
    its chain of clusters (:func:`_first_chain`)."""
    return bool(_first_chain(sc, system, plates, v, q))


def _polished(y, q, m, cs, c2, us, h):
    """The forces of the step from free velocities ``y`` solved far inside the solver's
    tolerance, from its solution ``q``: Newton's method in numpy on the slip equations
    ``g(q) = s(q)`` of every interface (a channel between rough plates, every interface
    with friction), with the slip law's slope on the side of its kink each force is on,
    one banded solve (scipy) an iteration, until the slip equations hold to 1e-4 of the
    solver's tolerance (asserted)."""
    from scipy.linalg import solve_banded

    from dvf.solvers.stepping import _mui
    q = q.copy()
    n = y.size
    k = h / np.r_[np.inf, m] + h / np.r_[m, np.inf]
    band = np.zeros((3, n + 1))
    band[0, 1:] = band[2, :-1] = -h / m  # interfaces i and i + 1 meet at layer i
    for _ in range(20):
        v = y + h / m * np.diff(q)
        size = np.maximum(np.abs(y), np.abs(v))
        scale = np.maximum(np.r_[0.0, size], np.r_[size, 0.0])
        a = np.abs(q)
        over = np.maximum(a - cs, 0.0)
        f = np.sign(q) * us * over / (c2 - a) - np.r_[v[0], np.diff(v), -v[-1]]
        if np.all(np.abs(f) <= 1e-4 * _mui.TOL * scale):
            return q
        band[1] = np.where(a > cs, us * (c2 - cs) / (c2 - a) ** 2, 0.0) + k
        q += solve_banded((1, 1), band, -f)
    raise AssertionError("the polishing Newton iteration did not converge")


def _first_chain(sc, system, plates, v, q):
    """The plugs of the state ``(v, q)`` that do not hold when the step is solved on its
    chain of clusters, built here with numpy (each cluster one layer of its mass; the
    forces inside rebuilt by momentum, and the slip each drives compared with the
    solve's tolerance of the plug's speed): ``(kind, a, b)`` for the plug of layers
    ``a..b-1``, ``kind`` "creep" where every force inside is over by at most
    ``_plugs.CREEP`` times the tolerance, else "break". None where the step is not
    collapsed (no forces yet, or more clusters than half the layers)."""
    from dvf.solvers.stepping import _mui, _plugs
    from dvf.solvers.stepping._tv import tv_work

    m, (cs, c2, us), h = system
    n = v.size
    first = np.r_[0, np.flatnonzero(np.diff(v) != 0) + 1]
    k = first.size
    if not np.any(q) or k > n / 2:
        return None
    bounds = np.r_[first, n]
    cs, c2, us = (np.broadcast_to(x, n + 1) for x in (cs, c2, us))
    rv, rq = v[first].copy(), q[bounds].copy()
    chain = (np.add.reduceat(m, first), (cs[bounds].copy(), c2[bounds].copy(),
                                          us[bounds].copy()), h)
    assert _mui.mui_advance(rv, sc.gz, chain, plates, rq, np.empty(k),
                            (np.empty((_mui.N_WORK, k + 2)), np.empty((4, k + 2), np.int64)),
                            (np.empty(k + 1), tv_work(k)), (np.empty(k), np.empty(k + 1)),
                            np.zeros(3, np.int64))
    free = v[first] + h * sc.gz
    accel = (rv - free) / h
    found = []
    for c in range(k):
        a, b = bounds[c], bounds[c + 1]
        if b - a < 2:
            continue
        inside = rq[c] + np.cumsum(m[a:b - 1] * accel[c])
        j = np.arange(a + 1, b)
        size = np.abs(inside)
        with np.errstate(divide="ignore", invalid="ignore"):
            slip = np.where(size > cs[j], us[j] * (size - cs[j]) / (c2[j] - size), 0.0)
        tol = _mui.TOL * max(abs(free[c]), abs(rv[c]))
        over = np.where((c2[j] > cs[j]) & (c2[j] > 0) & (size < c2[j]),
                        slip / tol if tol > 0 else np.where(slip > 0, np.inf, 0.0), np.inf)
        if np.all(over > 1) and over.max() <= _plugs.CREEP:
            found.append(("creep", a, b))
        elif np.any(over > 1):
            found.append(("break", a, b))
    return found
