"""Flow in a pipe (docs/model.md, E12): coaxial shells round a frictionless axis, the wall
rough, on the exact solver and the stepping solver."""

import numpy as np
import pytest
import xarray as xr
from scipy.optimize import minimize

import dvf
from dvf.solvers import event, stepping
from dvf.study import theory
from helpers import assert_cf, values

RHO, D, P, MU_D, MU_S = 1500.0, 1e-3, 20.0, 0.4, 0.6


def pipe(layers, profile, *, t_end=0.05, samples=6, **extra):
    table = {"geometry": "pipe", "layers": layers, "width": D, "density": RHO, "pressure": P,
             "mu_d": MU_D, "mu_s": MU_S, "profile": profile,
             "run": {"t_end": t_end, "samples": samples}}
    table.update(extra)
    return table


def _velocities(table, solver):
    sc = dvf.Scene.from_dict(dict(table, run=dict(table["run"], solver=solver)))
    mod = {"event": event, "stepping": stepping}[solver]
    return sc, mod.solve(sc, sc.initial_velocities(1)).velocity[0]


def test_shells_have_the_masses_and_capacities_of_a_pipe():
    sc = dvf.Scene.from_dict(pipe(5, values([1.0] * 5)))
    i = np.arange(1, 6)
    np.testing.assert_allclose(sc.mass, RHO * np.pi * D**2 * (2 * i - 1), rtol=1e-15)
    np.testing.assert_allclose(sc.dynamic_capacity, MU_D * P * 2 * np.pi * D * np.arange(6),
                               rtol=1e-15)
    assert sc.plate_a == "smooth" and sc.dynamic_capacity[0] == 0.0


@pytest.mark.parametrize("solver", ["event", "stepping"])
@pytest.mark.parametrize("layers", [1, 20])
def test_one_rigid_plug_accelerates_at_g_minus_2_mu_d_p_over_rho_r(solver, layers):
    """E12(a): the whole pipe as one plug, V0 + (g - 2 mu_d P / (rho R)) t, to 1e-12."""
    sc, v = _velocities(pipe(layers, values([2.0] * layers)), solver)
    acc = 9.81 - 2 * MU_D * P / (RHO * layers * D)
    expect = 2.0 + acc * np.asarray(sc.times)
    assert np.abs(v - expect[:, None]).max() <= 1e-12 * expect.max()


@pytest.mark.parametrize("solver", ["event", "stepping"])
def test_a_plug_that_decelerates_stops_at_its_time_and_is_held(solver):
    """E12(a): with 2 mu_d P / (rho R) > g a plug at V0 stops at V0 / (2 mu_d P / (rho R) -
    g), and there the wall holds it (rho g R <= 2 mu_s P)."""
    n = 20
    R = n * D
    g = 0.5 * 2 * MU_D * P / (RHO * R)
    assert RHO * g * R <= 2 * MU_S * P
    stop = 1.0 / (2 * MU_D * P / (RHO * R) - g)
    times = [0.25 * stop, 0.5 * stop, 0.75 * stop, 1.5 * stop, 3 * stop]
    sc, v = _velocities(pipe(n, values([1.0] * n), gravity=g,
                             run={"t_end": 3 * stop, "times": times}), solver)
    expect = np.maximum(1.0 - np.asarray(times) / stop, 0.0)
    assert np.abs(v - expect[:, None]).max() <= 1e-12
    assert np.all(v[-2:] == 0.0)


@pytest.mark.parametrize("solver", ["event", "stepping"])
def test_a_pipe_at_rest_is_held_exactly_when_rho_g_r_is_at_most_2_mu_s_p(solver):
    """E12(a): 20 shells of R = 0.02 m: rho g R = 294.3 Pa; held at 2 mu_s P = 300 Pa, not
    at 288 Pa."""
    n = 20
    for pressure, held in ((250.0, True), (240.0, False)):
        assert (RHO * 9.81 * n * D <= 2 * MU_S * pressure) == held
        _, v = _velocities(pipe(n, values([0.0] * n), pressure=pressure), solver)
        assert np.all(v == 0.0) == held


def _rof(v0, m, lam):
    """Independent weighted 1D ROF: min 1/2 sum m_i (u_i - v0_i)^2 + sum_j lam_j |u_(j+1) -
    u_j|, through its dual (box-constrained, smooth) with L-BFGS-B: u = v0 + M^-1 D^T p,
    |p_j| <= lam_j."""
    def dual(p):
        u = v0 + (np.r_[p, 0.0] - np.r_[0.0, p]) / m
        return 0.5 * np.sum(m * u * u), u[:-1] - u[1:]

    res = minimize(dual, np.zeros(v0.size - 1), jac=True, method="L-BFGS-B",
                   bounds=list(zip(-lam, lam)),
                   options={"ftol": 1e-16, "gtol": 1e-14, "maxiter": 100000, "maxcor": 50})
    p = res.x
    return v0 + (np.r_[p, 0.0] - np.r_[0.0, p]) / m


@pytest.mark.parametrize("solver", ["event", "stepping"])
def test_equal_coefficients_and_a_smooth_wall_are_weighted_rof(solver):
    """E12(b): mu_s = mu_d, wall smooth: v(t) - g t minimises 1/2 sum m_i (u_i - v0_i)^2 + t
    sum_j mu_d P 2 pi j d |u_(j+1) - u_j| (shell masses as data weights, capacities as edge
    weights), checked against an independent solve of that problem, to 1e-7 of the speeds
    (the tolerance of the L-BFGS-B solve)."""
    n, t = 30, 0.02
    table = pipe(n, {"kind": "white", "mean": 1.0, "amplitude": 0.3, "seed": 5},
                 mu_s=MU_D, plate_b="smooth", run={"t_end": t, "times": [t]})
    sc = dvf.Scene.from_dict(table)
    v0 = sc.initial_velocities(1)[0]
    if solver == "stepping":
        table["run"]["dt"] = t  # one implicit step is exact (E6)
    _, v = _velocities(table, solver)
    u = _rof(v0, sc.mass, t * sc.dynamic_capacity[1:n])
    assert np.abs(v[-1] - 9.81 * t - u).max() <= 1e-7 * np.abs(v0).max()
    assert 2 < np.unique(v[-1]).size < n  # plugs formed, and not just one


def test_graded_profiles_converge_at_e12c():
    """E12(c): the convergence time of random graded (increasing outward) profiles, 20
    members, against the exact solver to 1e-12 (the fit's prediction); and of decreasing
    ones, given as values."""
    table = pipe(25, {"kind": "graded", "mean": 2.0, "amplitude": 1.0, "random": True},
                 gravity=50.0, t_end=2.0, samples=2)
    sc, res = (lambda s: (s, event.solve(s, s.initial_velocities(20))))(
        dvf.Scene.from_dict(table))
    from dvf import profiles

    pred = theory.e2_times(sc, profiles.member_seeds(0, 20))
    assert pred is not None and np.all(np.isfinite(res.convergence_time))
    assert np.abs(res.convergence_time - pred).max() <= 1e-12 * pred.max()
    rng = np.random.default_rng(3)
    for _ in range(5):
        v0 = np.sort(rng.uniform(1.0, 2.0, 25))[::-1]
        sc = dvf.Scene.from_dict(dict(table, profile=values(v0)))
        T = event.solve(sc, v0[None, :]).convergence_time[0]
        assert abs(T - theory.pipe_graded(sc, v0)[0]) <= 1e-12 * T
    # where the wall may stop the flow, no prediction is made
    assert theory.e2_times(dvf.Scene.from_dict(dict(table, gravity=9.81)),
                           profiles.member_seeds(0, 2)) is None


@pytest.mark.parametrize("a,b", [(1, 1), (1, 4), (3, 3), (5, 9), (12, 20)])
def test_a_plug_of_shells_a_to_b_accelerates_as_e12d(a, b):
    """E12(d): shells a..b (1-based) as one plug. At a maximum (both neighbours slower) it
    decelerates relative to free fall at 2 mu_d P / (rho d w), w = b - a + 1, as in a
    channel; between a slower inner and a faster outer neighbour it accelerates at 2 mu_d P
    / (rho d (a + b - 1)), which a channel does not have. Measured over a time before any
    merge, to 1e-12 of the rate (b = N: the wall is its outer neighbour, at rest, and
    both pull back: 2 mu_d P / (rho d w))."""
    n, t = 20, 1e-4
    unit = 2 * MU_D * P / (RHO * D)
    lay = np.arange(1, n + 1)
    plug = (lay >= a) & (lay <= b)
    for kind in ("maximum", "monotone"):
        if kind == "maximum":
            v0 = np.where(plug, 2.0, 1.0)
            rate = -unit / (b - a + 1)
        else:
            if b == n:
                continue
            v0 = np.where(plug, 1.5, np.where(lay < a, 1.0, 2.0))
            rate = unit / (a + b - 1)
        sc = dvf.Scene.from_dict(pipe(n, values(v0), run={"t_end": t, "times": [t]}))
        v = event.solve(sc, v0[None, :]).velocity[0, -1]
        got = (v[plug] - v0[plug]) / t - 9.81
        assert np.ptp(v[plug]) == 0.0
        assert abs(got[0] - rate) <= 1e-12 * unit, (kind, got[0], rate)


def test_a_pipe_dataset_states_its_geometry_and_units(tmp_path):
    ds = dvf.simulate(pipe(10, {"kind": "white", "mean": 1.0, "seed": 1}))
    assert ds.attrs["geometry"] == "pipe"
    assert ds.mass.attrs["units"] == "kg m-1" and ds.body_force.attrs["units"] == "N m-1"
    np.testing.assert_allclose(ds.interface_area.values, 2 * np.pi * D * np.arange(11))
    dvf.write_netcdf(ds, tmp_path / "pipe.nc")
    assert_cf(tmp_path / "pipe.nc")
    with xr.open_dataset(tmp_path / "pipe.nc") as back:
        assert back.attrs["geometry"] == "pipe"
    assert dvf.simulate(pipe(10, values([1.0] * 10), geometry="channel")).attrs[
        "geometry"] == "channel"


def test_mu_of_i_in_a_pipe_holds_and_slides_as_the_static_bound_says():
    """mu(I) shells: the wall holds a pipe at rest where rho g R <= 2 mu_s P (mu(I) is mu_s
    at rest), and a rigid plug starts to slide where it does not."""
    n = 20
    for pressure, held in ((250.0, True), (240.0, False)):
        table = pipe(n, values([0.0] * n), pressure=pressure, mu_d=None,
                     friction={"law": "mu_of_i", "mu_2": 0.9, "i_0": 0.3},
                     run={"t_end": 0.05, "samples": 3, "dt": 1e-3})
        del table["mu_d"]
        _, v = _velocities(table, "stepping")
        assert np.all(v == 0.0) == held


@pytest.mark.parametrize("solver", ["event", "stepping"])
def test_a_plugs_share_of_the_section_is_its_area_not_its_width(solver):
    """max_plug_area_fraction: shells a..b cover (b^2 - (a-1)^2) / N^2 of the pipe's
    section, so two plugs of 4 shells at the axis and at the wall cover 16 and 264 of 400
    parts; in a channel each covers 4/20. Exact (rounding only), from every solver's own
    observables, and the same as the reference computation from the velocities."""
    from dvf.observables import cluster_stats

    n = 20
    v0 = np.r_[[3.0] * 4, np.linspace(1.0, 2.0, 12), [0.5] * 4]  # plugs 1..4 and 17..20
    for geometry, share in (("pipe", (n**2 - 16**2) / n**2), ("channel", 4 / n)):
        table = pipe(n, values(v0), geometry=geometry, run={"t_end": 1e-6, "times": [0.0]})
        if geometry == "channel":
            table["plate_a"] = "rough"
        sc = dvf.Scene.from_dict(dict(table, run=dict(table["run"], solver=solver)))
        res = {"event": event, "stepping": stepping}[solver].solve(sc, v0[None, :])
        got = res.observables["max_plug_area_fraction"][0, 0]
        assert abs(got - share) <= 1e-15, (geometry, got, share)
        ref = cluster_stats(v0, sc.plate_a, sc.plate_b, geometry=geometry)
        assert ref["max_plug_area_fraction"] == got
    # no plug: 0
    assert cluster_stats(np.arange(5.0), geometry="pipe")["max_plug_area_fraction"] == 0.0


def test_a_pipe_of_uniform_shells_never_splits_or_crosses():
    """docs/model.md ("A pipe of uniform shells cannot split either"): with uniform
    density and coefficients the internal force bound (A b + k^2)/(b + A) <= k keeps
    every internal interface below its static bound; the full split checks, run on
    rough profiles, rough and smooth walls and strong gravity, find only merges and the
    wall's sticks and releases."""
    from dvf.solvers import event

    kinds = set()
    for seed, wall, g, prof in ((0, "rough", 9.81, "white"), (1, "rough", 200.0, "random_walk"),
                                (2, "smooth", 0.0, "white"), (3, "rough", 0.0, "random_walk")):
        sc = dvf.Scene.from_dict({
            "geometry": "pipe", "layers": 300, "width": 1e-3, "density": 1500.0,
            "pressure": 100.0, "mu_d": 0.3, "mu_s": 0.5, "gravity": g, "plate_b": wall,
            "profile": {"kind": prof, "mean": 0.5, "amplitude": 1.0, "seed": seed},
            "run": {"t_end": 5.0, "samples": 5}})
        v0 = sc.initial_velocities(2)
        res = event.solve(sc, v0, events=True, split_checks=True)
        assert res.settings["split_checks"] == 1  # the full checks ran
        kinds |= {event.SOLVER.event_kinds[k] for k in res.events["kind"]}
        # so dvf runs such a pipe without the internal scans, with the same results
        fast = event.solve(sc, v0, events=True)
        assert fast.settings["split_checks"] == 2 and not event.splits_inside(sc)
        assert np.array_equal(fast.velocity, res.velocity)
        assert all(np.array_equal(fast.events[k], res.events[k]) for k in res.events)
        for name, obs in res.observables.items():
            assert np.array_equal(fast.observables[name], obs, equal_nan=True), name
        assert np.array_equal(fast.convergence_time, res.convergence_time, equal_nan=True)
    assert "merge" in kinds and kinds <= {"merge", "stick", "release"}, kinds
    graded = dvf.Scene.from_dict({
        "geometry": "pipe", "layers": 4, "width": 1e-3, "density": [1.0, 2.0, 1.0, 1.0],
        "pressure": 1.0, "mu_d": 0.3, "mu_s": 0.5, "profile": {"kind": "white"},
        "run": {"t_end": 1.0, "samples": 2}})
    assert event.splits_inside(graded)  # not uniform: the derivation says nothing
