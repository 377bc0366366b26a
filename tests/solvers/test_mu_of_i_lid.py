"""mu(I) inclines for any plate-A pressure (docs/model.md, "E10 under a lid", the three
regimes and the arrest time) and the grain-scale inertial number, against the solver."""

import math

import numpy as np
import pytest
import xarray as xr

import dvf
from dvf.solvers import stepping
from dvf.study import fit, theory, verdicts

#: glass beads (Jop, Forterre and Pouliquen, Nature 441 (2006) 727)
MU_S, MU_2, I_0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279
NOISE = {"kind": "white", "mean": 0.5, "amplitude": 0.1, "seed": 3}


def incline(theta, pressure=0.0, *, layers=40, width=1e-3, t_end=80.0, samples=81, dt=1e-2,
            profile=None, **friction):
    """Glass beads on a slope of ``theta`` degrees under a smooth lid pressing ``pressure``."""
    return dvf.Scene.from_dict({
        "layers": layers, "width": width, "density": 1500.0, "pressure": pressure,
        "mu_s": MU_S, "tilt": 90.0 - theta, "plate_a": "smooth", "plate_b": "rough",
        "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0, **friction},
        "profile": profile or NOISE, "run": {"t_end": t_end, "samples": samples, "dt": dt}})


def run(scene, members=1):
    return stepping.solve(scene, scene.initial_velocities(members))


def test_stress_ratio_and_boundaries():
    """r_j = W_j sin(theta) / (P + W_j cos(theta)): tan(theta) at every depth without a
    lid, below it and rising with depth under one; the regime boundaries are atan(mu_s)
    and atan(mu_2) without a lid (to 1e-9 degrees) and where r_N reaches them under one."""
    free, lid = incline(25.0), incline(25.0, 100.0)
    r = theory.stress_ratio(free)
    np.testing.assert_allclose(r[1:], math.tan(math.radians(25.0)), rtol=1e-14)
    r = theory.stress_ratio(lid)
    w = np.arange(41) * 1500.0 * 1e-3 * 9.81
    th = math.radians(25.0)
    np.testing.assert_allclose(r, w * math.sin(th) / (100.0 + w * math.cos(th)), rtol=1e-13)
    assert np.all(np.diff(r) > 0) and r[-1] < math.tan(th)
    lo, hi = theory.incline_boundaries(free)
    assert abs(lo - 20.9) < 1e-9 and abs(hi - 32.76) < 1e-9
    lo, hi = theory.incline_boundaries(lid)
    assert theory.stress_ratio(lid, lo)[-1] == pytest.approx(MU_S, rel=1e-12)
    assert theory.stress_ratio(lid, hi)[-1] == pytest.approx(MU_2, rel=1e-12)
    assert 24.3 < lo < 24.4 and 38.0 < hi < 38.1


@pytest.mark.parametrize("pressure", [0.0, 30.0, 100.0, 300.0])
def test_regimes_under_a_lid_are_the_solvers_on_both_sides_of_each_boundary(pressure):
    """At 1.5 degrees either side of both boundaries of incline_boundaries, from a moving
    white-noise start: the regime measured (verdicts.steady_flow) is the one predicted; a
    steady flow is the steady profile to 1e-8 (stuck cap and all) and relaxes to it in
    E11's time at the run's dt to RELAX_TOL; an arrested one is at rest; an accelerating
    one still gains speed. Runs last 40 relaxation times where that is long."""
    lo, hi = theory.incline_boundaries(incline(25.0, pressure))
    for theta, expect in ((lo - 1.5, "arrest"), (lo + 1.5, "steady"), (hi - 1.5, "steady"),
                          (hi + 1.5, "accelerating")):
        rate = theory.relaxation_rate(incline(theta, pressure))
        t_end = 80.0 if rate is None else max(80.0, 40.0 / rate)
        sc = incline(theta, pressure, t_end=t_end)
        res = run(sc, members=2)
        flow = verdicts.steady_flow(np.asarray(sc.times), res.velocity, sc)
        assert flow["flow_regime_predicted"] == flow["flow_regime"] == expect, (theta, flow)
        if expect == "steady":
            assert flow["profile_error"] < 1e-8, (theta, flow["profile_error"])
            assert abs(flow["relaxation_time"] / flow["relaxation_time_predicted_dt"] - 1) \
                < fit.RELAX_TOL, (theta, flow)
        elif expect == "arrest":
            assert np.all(res.velocity[:, -10:] == 0.0)
        else:
            assert np.all(np.diff(res.velocity[0, -5:, 0]) > 0)


def test_a_lid_arrests_a_flow_a_free_surface_keeps_and_steadies_one_that_would_accelerate():
    """P = 100 Pa on 40 layers: at 24 degrees (tan > mu_s) the flow stops; at 35 degrees
    (tan > mu_2) it is steady, the top 9 interfaces stuck, the surface at 6.4934 m/s,
    which the solver reaches to 1e-8."""
    assert theory.incline_regime(incline(24.0)) == "steady"
    sc = incline(24.0, 100.0, t_end=20.0)
    assert theory.incline_regime(sc) == "arrest"
    assert np.all(run(sc).velocity[0, -1] == 0.0)
    assert theory.incline_regime(incline(35.0)) == "accelerating"
    sc = incline(35.0, 100.0, t_end=300.0, samples=3, profile={"kind": "values",
                                                               "values": [0.0] * 40})
    flow = theory.incline_flow(sc)
    assert flow.regime == "steady"
    assert np.count_nonzero(flow.inertial[1:] == 0.0) == 9
    assert np.all(flow.velocity[:10] == flow.velocity[0])  # the cap moves as one plug
    assert flow.velocity[0] == pytest.approx(6.4934, abs=1e-4)
    got = run(sc).velocity[0, -1]
    assert np.abs(got - flow.velocity).max() / flow.velocity[0] < 1e-8


def test_at_tan_theta_equal_mu_2_the_speed_grows_as_the_square_root_of_time():
    """P = 0, tan(theta) = mu_2: the drive exceeds mu(I) P by (mu_2 - mu_s) i_0 / I P, which
    falls like 1 / v, so v ~ sqrt(t): the local exponent of the surface velocity against
    time between 10^4 and 10^5 s is 0.5 within 0.03 (measured 0.502 with 40 layers)."""
    theta = math.degrees(math.atan(MU_2))
    sc = dvf.Scene.from_dict({
        "layers": 10, "width": 1e-3, "density": 1500.0, "pressure": 0.0, "mu_s": MU_S,
        "tilt": 90.0 - theta, "plate_a": "smooth", "plate_b": "rough",
        "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0},
        "profile": {"kind": "values", "values": [0.0] * 10},
        "run": {"times": [1e4, 1e5], "dt": 2.0}})
    v = run(sc).velocity[0, :, 0]
    exponent = math.log(v[1] / v[0]) / math.log(10.0)
    assert abs(exponent - 0.5) < 0.03, exponent


def test_the_convergence_time_is_the_arrest_time_only_without_a_lid():
    """1.5 degrees below the arrest boundary, 10 layers from white noise, dt = 1 ms: with P =
    0 the stack is one cluster only at rest, so it is at rest at every output time after
    its convergence time; under a lid of 300 Pa it becomes one plug that still slides on
    plate B (measured: from 0.176 s to 0.216 s). verdicts.arrest_time is the first output time
    from which it stays at rest."""
    for pressure in (0.0, 300.0):
        theta = theory.incline_boundaries(incline(25.0, pressure, layers=10))[0] - 1.5
        sc = incline(theta, pressure, layers=10, t_end=1.0, samples=1001, dt=1e-3)
        res = run(sc)
        t, v = np.asarray(sc.times), res.velocity[0]
        after = t >= res.convergence_time[0]
        at_rest = np.all(v == 0.0, axis=1)
        one_plug = np.all(v == v[:, :1], axis=1)
        assert at_rest[-1] and np.all(one_plug[after])
        first = t[np.argmax(np.logical_and.accumulate(at_rest[::-1])[::-1])]
        assert verdicts.arrest_time(t, res.velocity) == first
        if pressure == 0.0:
            assert np.all(at_rest[after]) and first == t[after][0]
        else:
            assert not np.all(at_rest[after]) and first - res.convergence_time[0] > 0.02


def test_e11_under_a_lid_is_the_solvers_relaxation():
    """A lid of 50 Pa at 30 degrees: a stuck cap over a sliding bed; the relaxation from rest
    is E11 over the blocks at the run's dt to 1e-3 (the cap moves as one block)."""
    sc = incline(30.0, 50.0)
    rate = theory.relaxation_rate(sc)
    flow = theory.incline_flow(sc)
    assert 0 < np.count_nonzero(flow.inertial[1:] == 0.0) < 40
    sc = incline(30.0, 50.0, t_end=25.0 / rate, samples=201,
                 profile={"kind": "values", "values": [0.0] * 40})
    tau = verdicts.relaxation_times(np.asarray(sc.times), run(sc).velocity, flow.velocity)[0]
    assert abs(tau / theory.relaxation_time_implicit(rate, 1e-2) - 1) < 1e-3, tau


def test_default_grain_scale_is_todays_inertial_number_bit_for_bit():
    """grain_size = width and solid_fraction = 1, given or not: the slip scale is i_0 sqrt(P /
    rho) bit for bit and so is the run."""
    plain = incline(25.0, t_end=2.0, samples=3)
    given = incline(25.0, t_end=2.0, samples=3, grain_size=1e-3, solid_fraction=1.0)
    np.testing.assert_array_equal(plain.slip_scale,
                                  plain.i_0 * np.sqrt(plain.pressure / plain.interface_density))
    np.testing.assert_array_equal(given.slip_scale, plain.slip_scale)
    np.testing.assert_array_equal(run(given).velocity, run(plain).velocity)


def test_with_a_grain_size_the_steady_flow_does_not_depend_on_the_resolution():
    """A 40 mm glass-bead incline at 25 degrees, d_g = 0.5 mm, phi = 0.6: from 20 to 40 to 80
    layers the steady profile (at the coarser stack's layers: the mean of two finer
    ones) changes by 1.9% then 0.95% of the surface speed, first order in 1/N (ratio 2 +-
    0.2), and the surface speed tends to the continuum Bagnold value (2/3) I sqrt(phi g cos
    theta) h^(3/2) / d_g; the solver reaches each profile to 1e-8. With one grain per layer
    (the default) doubling the layers nearly doubles the speeds."""
    h = 0.04

    def steady(n, **grain):
        sc = incline(25.0, layers=n, width=h / n, t_end=100.0, samples=2,
                     profile={"kind": "values", "values": [0.0] * n}, **grain)
        return sc, theory.steady_incline(sc)

    grain = {"grain_size": 5e-4, "solid_fraction": 0.6}
    changes, prev = [], None
    for n in (20, 40, 80):
        sc, v = steady(n, **grain)
        assert np.abs(run(sc).velocity[0, -1] - v).max() / v[0] < 1e-8
        if prev is not None:
            changes.append(np.abs(0.5 * (v[0::2] + v[1::2]) - prev).max() / prev[0])
        prev = v
    assert 0.015 < changes[0] < 0.025 and 1.8 < changes[0] / changes[1] < 2.2, changes
    i_theta = theory.incline_flow(sc).inertial[-1]
    th = math.radians(25.0)
    continuum = 2 / 3 * i_theta * math.sqrt(0.6 * 9.81 * math.cos(th)) * h ** 1.5 / 5e-4
    assert abs(prev[0] / continuum - 1) < 0.015
    assert steady(40)[1][0] / steady(20)[1][0] > 1.9


def test_largest_inertial_number_is_recorded_and_flagged_beyond_the_fitted_range(tmp_path):
    """Every mu(I) run records the largest I at a step end: I_theta in a steady flow; past
    0.5 (here a lid of 100 Pa at 36 degrees: steady with I_N = 1.41 at the bottom) the run
    dataset carries inertial_number_warning, and the CF checker still passes."""
    from helpers import assert_cf

    sc = incline(25.0, t_end=60.0, samples=3, profile={"kind": "values", "values": [0.0] * 40})
    res = run(sc)
    assert res.extras["max_inertial_number"][0] == pytest.approx(theory.incline_flow(sc).inertial[-1],
                                                       rel=1e-6)
    calm = dvf.simulate(dict(sc.source))
    assert calm.attrs["max_inertial_number"] < 0.5
    assert "inertial_number_warning" not in calm.attrs
    fast = incline(36.0, 100.0, t_end=400.0, samples=3)  # 22 relaxation times
    ds = dvf.simulate(dict(fast.source))
    assert ds.attrs["max_inertial_number"] == pytest.approx(
        theory.incline_flow(fast).inertial[-1], rel=1e-6)
    assert ds.attrs["max_inertial_number"] > 1.4
    assert "beyond the I <= 0.5" in ds.attrs["inertial_number_warning"]
    dvf.write_netcdf(ds, tmp_path / "fast.nc")
    assert_cf(tmp_path / "fast.nc")
    with xr.open_dataset(tmp_path / "fast.nc") as back:
        assert float(back.grain_size) == 1e-3 and float(back.solid_fraction) == 1.0
