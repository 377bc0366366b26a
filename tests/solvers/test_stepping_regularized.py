"""Time-stepping (Moreau-Jean with an exact TV prox) and regularised solvers (docs/model.md, numerical methods)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

import dvf
from dvf.errors import InputError
from dvf.solvers import event, regularized, stepping
from dvf.solvers.stepping._tv import tv_prox, tv_work
from helpers import assert_cf


def prox(y, m, lam):
    out = np.empty(y.size)
    visits = tv_prox(y, m, lam, out, *tv_work(y.size))
    return out, visits


def objective(v, y, m, lam):
    return (0.5 * np.sum(m * (v - y) ** 2) + lam[0] * abs(v[0])
            + np.sum(lam[1:-1] * np.abs(np.diff(v))) + lam[-1] * abs(v[-1]))


def prox_reference(y, m, lam):
    """The same problem through its dual, a box-constrained least-squares problem solved
    by scipy's BVLS: v = y - D^T z / m with |z| <= lam (D: differences and plate rows)."""
    n = y.size
    rows, bound = [], []
    if lam[0] > 0:
        rows.append(np.eye(n)[0])
        bound.append(lam[0])
    for k in range(1, n):
        if lam[k] > 0:  # a zero weight couples nothing (and a zero-width box upsets BVLS)
            r = np.zeros(n)
            r[k], r[k - 1] = 1.0, -1.0
            rows.append(r)
            bound.append(lam[k])
    if lam[n] > 0:
        rows.append(-np.eye(n)[n - 1])
        bound.append(lam[n])
    if not rows:
        return y.copy()
    D, bound = np.array(rows), np.array(bound)
    res = lsq_linear((D / np.sqrt(m)).T, np.sqrt(m) * y, bounds=(-bound, bound),
                     method="bvls", tol=1e-15)
    return y - D.T @ res.x / m


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 14).flatmap(lambda n: st.tuples(
    st.lists(st.floats(-1e3, 1e3), min_size=n, max_size=n),
    st.lists(st.floats(0.05, 5.0), min_size=n, max_size=n),
    # weights 0 or >= 1e-3: BVLS (the reference, not the DP) goes wrong on boxes of
    # width 1e-16
    st.lists(st.one_of(st.just(0.0), st.floats(1e-3, 50.0)), min_size=n + 1, max_size=n + 1),
    st.booleans(), st.booleans())))
def test_prox_equals_the_convex_solution(case):
    """Random weighted problems, plates on or off: the DP solution equals the dual
    (BVLS) solution to 1e-9 of the data scale."""
    y, m, lam, plate_a, plate_b = (np.array(case[0]), np.array(case[1]), np.array(case[2]),
                                   case[3], case[4])
    lam[0] *= plate_a
    lam[-1] *= plate_b
    got, _ = prox(y, m, lam)
    ref = prox_reference(y, m, lam)
    assert objective(got, y, m, lam) <= objective(ref, y, m, lam) * (1 + 1e-12) + 1e-12
    scale = max(1.0, np.abs(y).max(), lam.max() / m.min())
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * scale)


def test_prox_against_condat_tvd_with_uniform_weights():
    tvd = pytest.importorskip("TVDCondat2013")
    rng = np.random.default_rng(3)
    for n, lam in ((10, 0.3), (1000, 2.0), (5000, 40.0)):
        y = np.cumsum(rng.normal(size=n))
        edges = np.full(n + 1, lam)
        edges[0] = edges[-1] = 0.0  # no plates: plain TV denoising
        got, _ = prox(y, np.ones(n), edges)
        np.testing.assert_allclose(got, tvd.tvd_2017(y, lam), atol=1e-9 * np.abs(y).max())


def test_prox_stays_linear_on_the_slow_case_of_condat_2013():
    """A steep ramp with a large weight (about 0.3 N flattened at each end) makes
    Condat's 2013 algorithm quadratic; the DP visits at most 4N + 2 knots whatever N."""
    for n in (1000, 16000, 256000):
        y = np.arange(n, dtype=float)
        lam = np.full(n + 1, (0.3 * n) ** 2 / 2)
        lam[0] = lam[-1] = 0.0
        out, visits = prox(y, np.ones(n), lam)
        assert visits <= 4 * n + 2, (n, visits)
        # the exact solution: ends flattened to keep the mean, middle untouched
        assert out[n // 2] == y[n // 2] and out[0] == out[1] and out[-1] == out[-2]
        assert abs(out.mean() - y.mean()) < 1e-9 * n


def channel(n=100, t_end=2.0, samples=41, **kw):
    d = {"layers": n, "width": 1e-3, "density": 1500.0, "pressure": 100.0, "mu_d": 0.3,
         "mu_s": 0.5, "profile": {"kind": "white", "mean": 5.0, "seed": 1},
         "run": {"t_end": t_end, "samples": samples}}
    d.update(kw)
    return dvf.Scene.from_dict(d)


def test_stepping_is_exact_in_one_step_on_e6():
    """Both plates smooth, mu_s = mu_d: the flow is TV denoising, so one implicit step of
    the whole duration equals the exact solution (to 1e-11 relative)."""
    sc = dvf.Scene.from_dict({
        "layers": 60, "width": 0.01, "density": [1.0 + (i % 7) / 3 for i in range(60)],
        "pressure": 2.0, "mu_d": 0.4, "mu_s": 0.4, "plate_a": "smooth", "plate_b": "smooth",
        "profile": {"kind": "random_walk", "amplitude": 3.0, "seed": 4},
        "run": {"times": [0.0, 0.37]}})
    v0 = sc.initial_velocities(2)
    ex = event.solve(sc, v0)
    one = stepping.solve(sc, v0, dt=1.0)
    assert (one.work_count == 1).all()
    np.testing.assert_allclose(one.velocity, ex.velocity, rtol=1e-11, atol=1e-11)
    np.testing.assert_array_equal(one.observables["cluster_count"], ex.observables["cluster_count"])


def test_stepping_converges_at_first_order():
    """Time to a single plug of random-walk channels (8 members; in merge-only scenes the
    velocities themselves come out exact once the clusters agree, by momentum balance, so
    the timing of the merges is where the error is): the measured order of the mean error
    in dt is between 0.8 and 1.2."""
    dts = np.array([1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5])
    walk = channel(100, t_end=20.0, samples=2,
                   profile={"kind": "random_walk", "amplitude": 0.3, "mean": 5.0, "seed": 2})
    v0 = walk.initial_velocities(8)
    exact = event.solve(walk, v0).convergence_time
    assert np.isfinite(exact).all()
    err = [np.abs(stepping.solve(walk, v0, dt=dt).convergence_time - exact).mean()
           for dt in dts]
    order = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert 0.8 < order < 1.2, (err, order)


def test_stepping_reproduces_e2_and_e4_as_dt_shrinks():
    """E2: a graded channel's time to one plug approaches eq. (8) like dt (error below
    3 dt at every dt). E4: the plug at a quadratic maximum has the exact solver's width."""
    sc = dvf.Scene.from_dict({
        "layers": 40, "width": 0.01, "density": 1500.0, "pressure": 100.0, "mu_d": 0.3,
        "mu_s": 0.5, "profile": {"kind": "graded", "mean": 5.0, "amplitude": 2.0,
                                 "random": True, "seed": 5},
        "run": {"t_end": 20.0, "samples": 2}})
    v0 = sc.initial_velocities(1)
    T = sc.mass[0] / (2 * 0.3 * 100.0) * np.sum(v0[0] - v0[0].min())
    for dt in (1e-2, 1e-3, 1e-4):
        got = stepping.solve(sc, v0, dt=dt).convergence_time[0]
        assert 0 <= got - T < 3 * dt, (dt, got, T)
    par = dvf.Scene.from_dict({
        "layers": 800, "width": 1.0 / 800, "density": 1.0, "pressure": 1.0, "mu_d": 0.3,
        "mu_s": 0.5, "profile": {"kind": "parabola", "mean": 10.0, "curvature": 1.0},
        "run": {"times": [0.0, 1e-3, 2e-3]}})
    pv = par.initial_velocities(1)
    ex = event.solve(par, pv)
    st_ = stepping.solve(par, pv, dt=2e-7)
    w_ex = ex.observables["extremal_plug_width"][0, 1:] * par.width
    w_st = st_.observables["extremal_plug_width"][0, 1:] * par.width
    np.testing.assert_allclose(w_st, w_ex, rtol=0.02)
    np.testing.assert_allclose(w_ex, (12 * 0.3 * np.array([1e-3, 2e-3]) / 1.0) ** (1 / 3),
                               rtol=0.03)


def test_regularized_error_shrinks_like_eps_on_the_channel():
    """Max velocity error at the output times against the exact solution, tolerances far
    below eps: a tenfold smaller eps cuts the error by a factor between 3 and 30."""
    sc = channel(50, t_end=0.5, samples=11)
    v0 = sc.initial_velocities(1)
    ex = event.solve(sc, v0)
    errs = []
    for eps in (1e-2, 1e-3):
        res = regularized.solve(sc, v0, eps=eps, method="LSODA", rtol=1e-9, atol=1e-12)
        errs.append(np.abs(res.velocity - ex.velocity).max())
    assert 3 < errs[0] / errs[1] < 30, errs
    assert errs[1] < 0.2


def test_regularized_stuck_plug_creeps_at_order_eps():
    """A stack that rough plates hold at rest (weight W = mu_d P, half of what they can
    hold with dynamic friction) stays at rest in the exact model; in the regularised one
    each plate carries W/2 = mu_d P tanh(v/eps), so the layers next to the plates creep at
    v = eps atanh(1/2), and the middle faster."""
    weight = 10 * 0.01 * 1.0 * 9.81
    sc = dvf.Scene.from_dict({
        "layers": 10, "width": 0.01, "density": 1.0, "pressure": weight / 0.3, "mu_d": 0.3,
        "mu_s": 0.5, "profile": {"kind": "values", "values": [0.0] * 10},
        "run": {"times": [0.0, 5.0, 10.0]}})
    assert (event.solve(sc, np.zeros((1, 10))).velocity == 0).all()  # exact: stays put
    for eps in (1e-3, 1e-4):
        res = regularized.solve(sc, np.zeros((1, 10)), eps=eps, method="Radau",
                                rtol=1e-10, atol=1e-14)
        v = res.velocity[0, -1]
        np.testing.assert_allclose(v[[0, -1]], eps * np.arctanh(0.5), rtol=1e-3)
        assert v.max() < 10 * eps


def test_solver_options_are_validated_and_named():
    with pytest.raises(InputError) as err:
        channel(run={"t_end": 1.0, "solver": "stepping", "dt": -1.0})
    assert err.value.key == "run.dt"
    with pytest.raises(InputError) as err:
        channel(run={"t_end": 1.0, "solver": "stepping", "dt": 2.0})
    assert err.value.key == "run.dt" and "the limit is dt <= t_end" in str(err.value)
    with pytest.raises(InputError) as err:
        channel(run={"t_end": 1.0, "solver": "event", "dt": 0.1})
    assert err.value.key == "run.dt"  # not an option of the exact solver
    with pytest.raises(InputError) as err:
        channel(run={"t_end": 1.0, "solver": "regularized", "method": "Euler"})
    assert err.value.key == "run.method"
    sc = channel(run={"t_end": 1.0, "solver": "regularized"})
    assert sc.solver_options == {"eps": 1e-3, "method": "Radau", "rtol": 1e-6, "atol": 1e-9,
                                 "plug_tol": 1e-2}


def test_every_solver_through_simulate_gives_the_same_dataset_layout():
    base = {"layers": 30, "width": 1e-3, "density": 1500.0, "pressure": 100.0, "mu_d": 0.3,
            "mu_s": 0.5, "profile": {"kind": "white", "mean": 5.0, "seed": 1}}
    sets = []
    for solver, opts in (("event", {}), ("stepping", {"dt": 1e-4}),
                         ("regularized", {"eps": 1e-3, "method": "LSODA"})):
        ds = dvf.simulate(dict(base, run={"t_end": 0.5, "samples": 6, "solver": solver,
                                          **opts}), events=False)
        assert ds.attrs["solver"] == solver
        sets.append(set(ds.variables))
    assert sets[0] == sets[1] == sets[2]


def test_work_precision_bench_writes_dataset_figure_and_report(tmp_path):
    from click.testing import CliRunner

    from dvf.cli import main

    out = tmp_path / "wp"
    res = CliRunner().invoke(main, ["bench", "work-precision", "-o", str(out), "--quick",
                                    "--limit", "2", "--repeat", "1"])
    assert res.exit_code == 0, res.output
    import xarray as xr

    with xr.open_dataset(out / "work_precision.nc") as ds:
        assert set(ds.solver.values) == {"event", "stepping", "regularized", "solve-nivp"}
        exact = ds.where(ds.solver == "event", drop=True)
        assert (exact.velocity_error_max < 1e-12).all() and exact.sizes["run"] == 6
        # mu(I): the steady state is E10 to 1e-8 at every dt (measured 1.5e-9 at the
        # coarsest), and the relaxation time converges to E11 at first order: its error
        # falls 10x per decade of dt, 7x at the coarsest (measured 0.28, 0.040, 0.0040).
        # The fit's last decade (deviations of 1e-6 to 1e-7 of the surface velocity) sees
        # the solve's tolerance of 1e-10: two solves within it of each other gave 7.011
        # and 6.998 for the first ratio, so the band is 6.5 to 13
        mui = ds.where(ds.scene == "mu_of_i_incline", drop=True)
        assert mui.sizes["run"] == 3 and (mui.final_error_max < 1e-8).all()
        err = mui.relaxation_time_error.values
        assert np.all((err[:-1] / err[1:] > 6.5) & (err[:-1] / err[1:] < 13)), err
    assert (out / "work_precision.png").read_bytes()[:4] == b"\x89PNG"
    assert "fastest regularized / exact" in (out / "report.md").read_text()
    assert "## Rate-dependent friction: the mu(I) incline" in (out / "report.md").read_text()
    assert_cf(out / "work_precision.nc")


@pytest.mark.parametrize("table,moves", [
    # sliding channel, random per-interface friction (merges only)
    pytest.param(dict(layers=25, mu_d=list(np.linspace(0.2, 0.35, 26)), mu_s=0.5,
                      profile={"kind": "white", "mean": 5.0, "amplitude": 1.0, "seed": 3}),
                 True, id="channel"),
    # a stack at rest hanging from the rough plate B by static friction: its weight
    # (1766 Pa) is above mu_d P (1200 Pa) and below mu_s P (2000 Pa), at every interface
    # (with mu_s = mu_d it would slide at 0.63 m/s by t_end)
    pytest.param(dict(layers=12, pressure=4000.0, plate_a="smooth",
                      profile={"kind": "values", "values": [0.0] * 12}), False, id="held"),
    # incline from rest, smooth plate A: static friction holds the lower part
    pytest.param(dict(layers=15, pressure=2000.0, mu_d=0.25, mu_s=0.4, plate_a="smooth",
                      tilt=30.0, profile={"kind": "values", "values": [0.0] * 15}),
                 True, id="incline"),
])
def test_solve_nivp_peer_is_moreau_jean(table, moves):
    """The solve-nivp peer's DAE (dvf.peers) with backward Euler at a fixed step is the
    Moreau-Jean scheme: it agrees with the stepping solver at the same dt to 1e-9 of the
    velocity scale (the largest speed, or for the held stack what its load and friction
    could reach by t_end; its Newton tolerance is 1e-10 on the residual; measured 1e-16 to
    1e-11), on a channel, a stack held by static friction and an incline."""
    pytest.importorskip("solve_nivp")
    from dvf.bench import peers

    base = dict(width=1e-2, density=1500.0, pressure=100.0, mu_d=0.3, mu_s=0.5,
                run={"t_end": 0.2, "samples": 5})
    scene = dvf.Scene.from_dict({**base, **table})
    v0 = scene.initial_velocities(1)
    dt = scene.t_end / 40
    ours = stepping.solve(scene, v0, dt=dt)
    peer = peers.nivp_solve(scene, v0, dt=dt)
    scale = np.abs(ours.velocity).max() or peers.velocity_scale(scene, v0)
    assert np.abs(peer.velocity - ours.velocity).max() <= 1e-9 * scale
    assert np.array_equal(peer.observables["cluster_count"], ours.observables["cluster_count"])
    if moves:
        assert np.abs(ours.velocity[0, -1] - ours.velocity[0, 0]).max() > 1e-3 * scale
    else:
        assert not ours.velocity.any()  # held exactly


def test_regularized_refuses_an_eps_that_is_not_small_against_the_speeds(tmp_path):
    """eps above a tenth of the run's largest speed makes tanh friction a viscosity: refused
    with a message naming run.eps and the limit; dvf run exits 2 and writes nothing."""
    from click.testing import CliRunner

    from dvf.cli import main

    path = tmp_path / "s.toml"
    path.write_text("""layers = 10
width = 0.01
density = 1.0
pressure = 1.0
mu_d = 0.3
mu_s = 0.3
gravity = 0.0
[profile]
kind = "values"
values = [1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 1.0, 2.0]
[run]
t_end = 1.0
solver = "regularized"
eps = 0.5
""")
    res = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "o.nc")])
    assert res.exit_code == 2, res.output
    line = res.stderr.strip()
    assert "run.eps" in line and "eps <= 0.1 x that speed" in line and "2 m/s" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    path.write_text(path.read_text().replace("eps = 0.5", "eps = 0.2"))
    res = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "o.nc"), "-q"])
    assert res.exit_code == 0, res.output
