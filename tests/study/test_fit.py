"""``dvf fit`` / ``dvf report``: exponent fits and their intervals, on synthetic data with a
known answer and on the paper's sweeps (docs/model.md E2, E4)."""

import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner


from dvf.study import fit, report, windows
from dvf.study.report import figures, tables
from dvf.study import sweep as sweep_mod
from dvf.cli import main

SWEEPS = Path(__file__).resolve().parents[2] / "sweeps"
T = np.logspace(-3, 2, 31)


def _synthetic(rng, beta, members, amplitude=2.0, member_sd=0.3, time_sd=0.2):
    """Members ``a_k t^beta (1 + noise)``: the ensemble mean is ``E[a] t^beta`` exactly."""
    a = amplitude * rng.lognormal(-member_sd ** 2 / 2, member_sd, size=(members, 1))
    noise = rng.lognormal(-time_sd ** 2 / 2, time_sd, size=(members, T.size))
    return a * T ** beta * noise


def test_bootstrap_interval_covers_the_true_exponent_about_95_percent():
    """200 trials of 40 members with a known exponent: the fit is unbiased (mean within 3
    standard errors of the truth) and the 95% BCa interval covers the truth in 90%-99% of
    trials (a binomial 95% rate gives 92%-98% with probability 0.999)."""
    rng = np.random.default_rng(11)
    opts = fit.FitOptions(window=(T[0], T[-1]), resamples=400, lattice=0.0)
    beta, trials = 0.4, 200
    got, covered = [], 0
    for _ in range(trials):
        y = _synthetic(rng, beta, 40)
        out, _ = fit.fit_growth(T, y, layers=1e9, opts=opts)
        got.append(out["beta"])
        covered += out["beta_ci_low"] <= beta <= out["beta_ci_high"]
        assert out["ci_method"] == "bca" and out["members_used"] == 40
    got = np.array(got)
    assert abs(got.mean() - beta) < 3 * got.std(ddof=1) / np.sqrt(trials), got.mean()
    assert 0.90 <= covered / trials <= 0.99, covered


T_LONG = np.logspace(-3, 3, 61)


def _crossover(rng, beta, members, t0, gamma, layers=1e4):
    """Members ``a_k t^beta (1 + (t0/t)^gamma) exp(eta_k(t))``: a crossover at small t
    (local slopes below beta, rising to it), member-to-member amplitudes, noise
    correlated in time (AR(1), 0.9 from one output time to the next), saturation."""
    a = 5.0 * rng.lognormal(0.0, 0.3, size=(members, 1))
    eta = np.empty((members, T_LONG.size))
    e = rng.normal(0.0, 0.15, members)
    for k in range(T_LONG.size):
        e = 0.9 * e + np.sqrt(1 - 0.81) * rng.normal(0.0, 0.15, members)
        eta[:, k] = e
    y = a * T_LONG ** beta * (1 + (t0 / T_LONG) ** gamma) * np.exp(eta)
    return np.minimum(y, 0.5 * layers)


@pytest.mark.parametrize("t0,gamma", [(0.05, 1.0), (0.3, 1.0)])
def test_automatic_window_intervals_are_calibrated_under_a_crossover(t0, gamma):
    """The coverage test: 300 ensembles of 50 members with a known exponent 0.5 and a
    crossover at small t, the window found automatically (and anew in every bootstrap
    resample). The 95% interval contains 0.5 in 90%-98% of them (measured: 94.7% and
    94.0%, seed 7, 500 resamples), and the estimates are unbiased within 3 standard
    errors of their mean."""
    rng = np.random.default_rng(7)
    opts = fit.FitOptions(resamples=500)
    got, covered, trials = [], 0, 300
    for _ in range(trials):
        out, _ = fit.fit_growth(T_LONG, _crossover(rng, 0.5, 50, t0, gamma), 1e4, opts)
        got.append(out["beta"])
        covered += out["beta_ci_low"] <= 0.5 <= out["beta_ci_high"]
        assert out["ci_method"] == "bca" and out["window_points"] >= opts.min_points
    got = np.array(got)
    assert 0.90 <= covered / trials <= 0.98, covered
    assert abs(got.mean() - 0.5) < 3 * got.std(ddof=1) / np.sqrt(trials), got.mean()


def test_window_found_away_from_the_lattice_scale_and_saturation():
    """One layer until the power law t^0.5 takes over, saturated at 100 of 200 layers: the
    window found lies in the scaling range (3 <= y <= saturation * N) and gives 0.5 to
    1e-9; a given window is used as given."""
    y = np.clip(10.0 * T ** 0.5, 1.0, 100.0)[None, :] * [[1.0], [1.01], [0.99]]
    out, (i, j) = fit.fit_growth(T, y, layers=200, opts=fit.FitOptions())
    assert out["window_flat"] == 1 and out["window_points"] == j - i + 1 >= 5
    assert np.all(y.mean(axis=0)[i:j + 1] >= 3.0) and np.all(y.mean(axis=0)[i:j + 1] <= 50.0)
    assert abs(out["beta"] - 0.5) < 1e-9
    given, (i2, j2) = fit.fit_growth(T, y, 200, fit.FitOptions(window=(0.1, 1.0)))
    assert given["window_start"] >= 0.1 and given["window_end"] <= 1.0
    assert abs(given["beta"] - 0.5) < 1e-9
    flat, _ = fit.fit_growth(T, np.full((2, T.size), 2.0), 200, fit.FitOptions())
    assert np.isnan(flat["beta"]) and flat["window_points"] == 0  # below the lattice scale


class _LayersGrid:
    """The part of a sweep's grid that :func:`fit.finite_size` reads."""

    def __init__(self, ns):
        self.keys = self.dims = ["layers"]
        self.values = [list(ns)]


def _fits_over_n(ns, beta, half):
    return xr.Dataset({"beta": ("layers", beta), "beta_ci_low": ("layers", beta - half),
                       "beta_ci_high": ("layers", beta + half),
                       "beta_predicted": ("layers", np.full(len(ns), 2.0))},
                      coords={"layers": ns})


def test_beta_inf_extrapolates_a_finite_size_correction():
    """beta(N) = 2 - 3 N^-0.3 measured at four N (10^3 to 10^6) with 95% intervals of
    known width (half-widths 0.03-0.04, those of ensembles of 50) and normal errors:
    beta_inf's interval contains 2 in 88%-99% of 200 trials, while the largest N's own
    interval nearly never does, and it is informative: median width below 0.3
    (measured 0.19). With three N or fewer it is NaN and says why."""
    from scipy import stats

    ns = np.array([1e3, 1e4, 1e5, 1e6])
    half = np.array([0.04, 0.03, 0.03, 0.03])
    sd = half / stats.norm.ppf(0.975)
    rng = np.random.default_rng(3)
    opts = fit.FitOptions()
    hit = last = 0
    widths = []
    for _ in range(200):
        beta = 2.0 - 3.0 * ns ** -0.3 + sd * rng.standard_normal(ns.size)
        out = fit.finite_size(_fits_over_n(ns, beta, half), _LayersGrid(ns), opts)
        lo, hi = out["beta_inf_ci_low"].item(), out["beta_inf_ci_high"].item()
        hit += lo <= 2.0 <= hi
        widths.append(hi - lo)
        assert out["beta_inf_consistent"].item() == float(lo <= 2.0 <= hi)
        last += abs(beta[-1] - 2.0) <= half[-1]
    assert 0.88 <= hit / 200 <= 0.99, hit
    assert last / 200 < 0.2, last
    assert np.median(widths) < 0.3, np.median(widths)
    for k in (2, 3):
        few = fit.finite_size(_fits_over_n(ns[:k], 2.0 - 3.0 * ns[:k] ** -0.3, half[:k]),
                              _LayersGrid(ns[:k]), opts, draws=100)
        assert np.isnan(few["beta_inf"].item())
        assert f"{k} layer count(s)" in few["beta_inf_reason"].item()
        assert "4 are needed" in few["beta_inf_reason"].item()


def test_verdicts_give_the_reason_of_a_disagreement():
    """The verdict reads how the local slopes bend over the window (half-width 0.02):
    toward the prediction is a crossover, falling over the window and on to the cap is
    saturation, and a window ending near the cap is not saturation by itself."""
    base = dict(beta=1.9, beta_ci_low=1.88, beta_ci_high=1.92, beta_predicted=2.0,
                slope_at_window_start=1.9, slope_at_window_end=1.91, slope_near_cap=1.91,
                window_end_fraction=0.01, window_flat=1, members_used=100, ci_method="bca")
    assert fit.beta_verdict(dict(base, beta_predicted=1.91))[:2] == (1.0, -0.5)
    ok, dist, why = fit.beta_verdict(base)
    assert ok == 0.0 and dist == pytest.approx(-5.0) and "outside the interval, 5 half-widths" in why
    rising = dict(base, slope_at_window_start=1.85, slope_at_window_end=1.97)
    assert "rising toward the prediction" in fit.beta_verdict(rising)[2]
    # near the cap, still rising (white noise): a crossover, not saturation
    assert "rising toward" in fit.beta_verdict(dict(rising, window_end_fraction=0.22))[2]
    assert "outside the interval" in fit.beta_verdict(dict(base, window_end_fraction=0.22))[2]
    falling = dict(base, slope_at_window_start=1.95, slope_at_window_end=1.85,
                   slope_near_cap=1.8, window_end_fraction=0.2)
    assert fit.beta_verdict(falling)[2].startswith("window reaches saturation: the local "
                                                    "slopes fall over it (1.95")
    # falling inside the window but not near the cap: not saturation
    assert "outside the interval" in fit.beta_verdict(dict(falling, slope_near_cap=1.96))[2]
    # a prediction below beta: slopes falling toward it are a crossover, never saturation
    above = dict(falling, beta_predicted=1.8)
    assert "falling toward the prediction" in fit.beta_verdict(above)[2]
    assert "outside the interval" in fit.beta_verdict(dict(rising, beta_predicted=1.8))[2]
    assert "no flat window" in fit.beta_verdict(dict(falling, window_flat=0))[2]
    assert "too few members (4)" in fit.beta_verdict(dict(base, members_used=4))[2]
    assert "no flat window" in fit.beta_verdict(dict(base, window_flat=0))[2]
    assert np.isnan(fit.beta_verdict(dict(base, beta_predicted=np.nan))[0])


def test_end_slopes_are_read_inside_the_window_and_up_to_the_cap():
    """A mean length t^1.5 up to t = 1, t^0.5 beyond: over a window [0.01, 1] both halves
    have slope 1.5 (nothing beyond the window enters), and near the cap 0.5."""
    t = np.logspace(-2, 2, 17)
    ybar = np.where(t <= 1.0, t ** 1.5, t ** 0.5)
    i, j = 0, int(np.nonzero(t == 1.0)[0][0])
    out = windows.end_slopes(t, ybar, (i, j), np.ones(t.size, bool))
    assert out["slope_at_window_start"] == pytest.approx(1.5, abs=1e-12)
    assert out["slope_at_window_end"] == pytest.approx(1.5, abs=1e-12)
    assert out["slope_near_cap"] == pytest.approx(0.5, abs=1e-12)
    ok = t <= 1.0  # the cap at the window's end: the last 3 points of the window
    assert windows.end_slopes(t, ybar, (i, j), ok)["slope_near_cap"] == pytest.approx(1.5)


def test_report_panels_by_kind_past_eight_curves_coloured_by_layers():
    import matplotlib.pyplot as plt

    keys = ["profile_kind", "layers"]
    points = [(k, n) for k in ("white", "random_walk", "smooth", "fbm") for n in (10, 100, 1000)]
    panels = figures._panels(keys, points)
    assert [title for title, _ in panels] == [f"profile_kind={k}" for k in
                                              ("white", "random_walk", "smooth", "fbm")]
    assert all(len(members) == 3 for _, members in panels)
    assert figures._panels(keys, points[:6]) == [("", list(range(6)))]  # few: one panel
    styles = figures._styles(keys, points[:6], plt)
    assert styles[0][0] == styles[3][0] and styles[0][0] != styles[1][0]  # colour: N
    assert styles[0][1] == styles[1][1] != styles[3][1]  # line style: kind


def test_censored_median_counts_nonconverged_members_as_later():
    t = np.array([1.0, 2.0, np.nan, 4.0, np.nan])
    assert windows.censored_median(t) == 4.0
    assert np.isnan(windows.censored_median(np.array([1.0, np.nan, np.nan])))
    out = fit.convergence_stats(t, fit.FitOptions(resamples=200))
    assert out["nonconverged_fraction"] == pytest.approx(0.4)
    assert out["convergence_time_mean"] == pytest.approx(7.0 / 3)


def _run(name, tmp_path, client):
    sw = sweep_mod.load_sweep(SWEEPS / f"{name}.toml")
    out, failures = sweep_mod.run(sw, tmp_path / f"{name}.nc", client=client, history="test")
    assert not failures
    with xr.open_dataset(out) as ds:
        return out, ds.load()


def test_parabola_sweep_gives_one_third_and_the_corrected_prefactor(tmp_path, client):
    """sweeps/paper_parabola.toml (E4, plugs at a quadratic maximum): one member per point, so the interval is
    the range of the local slopes over the window (not a confidence interval); at every
    (mu_d, C) it contains 1/3, and the range of w^3/t contains 12 lambda/C, 18 times the
    paper's value, which every range excludes. The verdicts say so."""
    out, ds = _run("paper_parabola", tmp_path, client)
    fits = fit.fit_dataset(ds)
    assert fits["beta"].dims == ("mu_d", "profile_curvature")
    assert (fits.ci_method == "slope_range").all()
    assert ((fits.beta_ci_low <= 1 / 3) & (1 / 3 <= fits.beta_ci_high)).all()
    assert (fits.beta_consistent == 1).all() and (fits.beta_verdict == "").all()
    assert (abs(fits.beta_distance) <= 1).all()
    assert (fits.beta_predicted == 1 / 3).all()
    pred = fits.prefactor_predicted
    lam = fits.mu_d * 1.0 / 1.0  # mu_d P / rho with P = rho = 1 in the sweep file
    np.testing.assert_allclose(pred, 12 * lam / fits["profile_curvature"], rtol=1e-12)
    assert ((fits.prefactor_ci_low <= pred) & (pred <= fits.prefactor_ci_high)).all()
    np.testing.assert_allclose(pred / fits.prefactor_paper, 18.0, rtol=1e-12)
    assert (fits.prefactor_paper < fits.prefactor_ci_low).all()
    assert (fits.window_points >= 20).all()
    folder = report.write_report(ds, fits, tmp_path / "rep", echo=lambda s: None).parent
    _check_report(folder, ["growth.png", "convergence.png"])
    text = (folder / "report.md").read_text()
    assert "18 times smaller" in text
    assert "range [" in text and "not a confidence interval" in text and "BCa" not in text
    given = fit.fit_dataset(ds, fit.FitOptions(window=(1e-5, 1e-3)))
    assert given.attrs["window_rule"].startswith("given")
    table = tables.format_table(given)  # windows marked g (given), never * (not flat)
    assert " g  " in table and "g given (--window)" in table and " *  " not in table
    assert "range [" in table and "members that are all the same" in table


def test_graded_sweep_gives_the_e2_time_member_by_member(tmp_path, client):
    """sweeps/paper_graded.toml (docs/model.md E2, eq. 8): every member's T equals
    rho d/(2 mu_d P) sum_m (v0_m - v0_1) recomputed from its seed, to 1e-10 relative;
    T grows about linearly with N (the sum has N terms of the same order)."""
    out, ds = _run("paper_graded", tmp_path, client)
    fits = fit.fit_dataset(ds, fit.FitOptions(observable="max_plug_width", resamples=500))
    assert (fits.convergence_time_max_rel_error < 1e-10).all()
    np.testing.assert_allclose(fits.convergence_time_predicted, fits.convergence_time_median,
                               rtol=1e-10)
    assert (fits.nonconverged_fraction == 0).all()
    a = fits.convergence_exponent.item()
    assert fits.convergence_exponent_ci_low <= a <= fits.convergence_exponent_ci_high
    # beside the exact expectation of eq. (8) over the same N, not beside 1
    np.testing.assert_allclose(a, fits.convergence_exponent_predicted.item(), rtol=1e-8)
    assert fits.convergence_exponent_reason.item() == ""
    folder = report.write_report(ds, fits, tmp_path / "rep", echo=lambda s: None).parent
    _check_report(folder, ["growth.png", "convergence.png", "scaling.png"])
    text = (folder / "report.md").read_text()
    assert "T from E2" in text and "median T ~ N^a" in text


def test_incline_sweep_gives_the_e8_onset_layers(tmp_path, client):
    """sweeps/paper_incline.toml (docs/model.md E8): with the shallowest rule the top
    floor(k*) + 1 layers go first and, where the stack below holds, stay the top cluster;
    where it does not, the deeper part breaks too and joins them (the top cluster is
    larger). The ratio rule slides the whole stack; nothing moves where k* > N."""
    out, ds = _run("paper_incline", tmp_path, client)
    fits = fit.fit_dataset(ds, fit.FitOptions(resamples=200))
    k = fits.critical_depth.sel(onset="shallowest").values
    inside = k < 40
    shallow = fits.onset_layers.sel(onset="shallowest").values
    holds = fits.onset_rest_holds.sel(onset="shallowest").values == 1
    ratio = fits.onset_layers.sel(onset="ratio").values
    n = np.floor(k) + 1
    assert (inside & holds).sum() >= 2 and (inside & ~holds).sum() >= 2
    np.testing.assert_array_equal(shallow[inside & holds], n[inside & holds])
    assert (shallow[inside & ~holds] > n[inside & ~holds]).all()
    assert (ratio[inside] == 40).all()
    assert (shallow[~inside] == 0).all() and (ratio[~inside] == 0).all() and (~inside).sum() >= 1
    folder = report.write_report(ds, fits, tmp_path / "rep", echo=lambda s: None).parent
    assert "n, paper eq. 9" in (folder / "report.md").read_text()


def _check_report(folder, figures):
    import matplotlib.image as mpimg

    text = (folder / "report.md").read_text()
    for name in figures:
        assert f"]({name})" in text
        img = mpimg.imread(folder / name)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
        assert img[..., :3].std() > 0.01  # not a blank image


def test_cli_fit_writes_the_named_variables_and_report_uses_them(tmp_path, client):
    out, _ = _run("paper_parabola", tmp_path, client)
    res = CliRunner().invoke(main, ["fit", str(out), "--confidence", "0.9",
                                    "--resamples", "200"])
    assert res.exit_code == 0, res.output
    fits_path = Path(str(out).replace(".nc", ".fits.nc"))
    with xr.open_dataset(fits_path) as f:
        for name in ("beta", "beta_ci_low", "beta_ci_high", "window_start", "window_end",
                     "members_used", "nonconverged_fraction", "beta_predicted",
                     "prefactor_predicted"):
            assert name in f, name
        # a parabola never becomes one cluster: the convergence times are left out, and why
        assert (f.nonconverged_fraction == 1).all() and "convergence_time_median" not in f
        assert re.search(r"convergence_time_median[^;]*: too few members converged",
                         f.attrs["omitted_variables"])
        assert f.attrs["confidence"] == 0.9
        lines = f.attrs["history"].splitlines()  # the sweep's line, then the fit's appended
        assert len(lines) == 2 and "dvf fit" in lines[1] and lines[0].endswith("test")
    assert "beta" in res.stdout and "90% CI" in res.stdout
    res = CliRunner().invoke(main, ["report", str(out), "-o", str(tmp_path / "r"),
                                    "--fits", str(fits_path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r" / "report.md").exists()


@pytest.mark.parametrize("args,key", [
    (["--window", "2", "1"], "--window"),
    (["--observable", "speed"], "--observable"),
    (["--confidence", "1.5"], "--confidence"),
    (["--saturation", "0"], "--saturation"),
    (["--saturation", "1.5"], "--saturation"),
])
def test_cli_fit_refuses_bad_options(tmp_path, args, key):
    path = tmp_path / "x.nc"
    xr.Dataset(attrs={"sweep": "x"}).to_netcdf(path)
    res = CliRunner().invoke(main, ["fit", str(path)] + args)
    assert res.exit_code == 2 and key in res.stderr, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.nc"]


def test_cli_fit_refuses_a_dataset_that_is_not_a_sweep(tmp_path):
    path = tmp_path / "run.nc"
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(path)
    for cmd in (["fit", str(path)], ["report", str(path), "-o", str(tmp_path / "r")]):
        res = CliRunner().invoke(main, cmd)
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and "not a dvf sweep dataset" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.nc"]


def test_cli_fit_refuses_an_observable_the_sweep_did_not_keep(tmp_path, client):
    text = (SWEEPS / "paper_parabola.toml").read_text()
    text = text.replace("[grid]", '[output]\nobservables = ["cluster_count"]\n\n[grid]')
    text = text.replace("layers = 4000", "layers = 200")
    path = tmp_path / "few.toml"
    path.write_text(text)
    sw = sweep_mod.load_sweep(path)
    out, _ = sweep_mod.run(sw, tmp_path / "few.nc", client=client, history="test")
    before = sorted(p.name for p in tmp_path.iterdir())
    res = CliRunner().invoke(main, ["fit", str(out)])
    assert res.exit_code == 2 and "extremal_plug_width is not in the dataset" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_pipe_against_channel_sweep_fits_both_and_predicts_only_for_the_channel(tmp_path,
                                                                                 client):
    """sweeps/pipe_vs_channel.toml (docs/model.md, E12): the geometry swept like any key.
    From white noise the fit gives the channel its E9 prediction (2) and the pipe none (not
    derived there); graded profiles converge member by member at E2 in the channel and at
    E12c in the pipe (to 1e-10), which is several times sooner; the report overlays all."""
    out, ds = _run("pipe_vs_channel", tmp_path, client)
    fits = fit.fit_dataset(ds, fit.FitOptions(resamples=300))
    assert list(fits.geometry.values) == ["channel", "pipe"]
    white = fits.sel(profile_kind="white")
    assert white.beta_predicted.sel(geometry="channel").item() == 2.0
    assert np.isnan(white.beta_predicted.sel(geometry="pipe").item())
    assert np.all(np.isfinite(white.beta.values))
    rows = {tuple(line.split()[:2]): line.split()
            for line in tables.format_table(fits).splitlines()[1:5]}
    assert rows["channel", "white"][5] == "2" and rows["pipe", "white"][5] == "-"
    graded = fits.sel(profile_kind="graded")
    assert (graded.convergence_time_max_rel_error < 1e-10).all()
    np.testing.assert_allclose(graded.convergence_time_predicted,
                               graded.convergence_time_median, rtol=1e-10)
    T = graded.convergence_time_median
    assert T.sel(geometry="pipe") < 0.5 * T.sel(geometry="channel")
    folder = report.write_report(ds, fits, tmp_path / "rep", echo=lambda s: None).parent
    _check_report(folder, ["growth.png", "convergence.png"])
    assert "E12c" in (folder / "report.md").read_text()


def test_identical_members_are_fitted_as_one_member():
    """A deterministic profile run as several members: no bootstrap over copies (its
    interval would have zero width), but the slope range of one member."""
    one = np.clip(10.0 * T ** 0.5 * (1 + 0.05 * np.sin(3 * np.log(T))), 1.0, 100.0)
    alone, _ = fit.fit_growth(T, one[None, :], 200, fit.FitOptions())
    copies, _ = fit.fit_growth(T, np.repeat(one[None, :], 8, axis=0), 200, fit.FitOptions())
    assert copies["ci_method"] == alone["ci_method"] == "slope_range"
    assert copies["beta_ci_high"] - copies["beta_ci_low"] > 0
    for name in ("beta", "beta_ci_low", "beta_ci_high", "window_start", "window_end"):
        assert copies[name] == pytest.approx(alone[name], rel=1e-12), name  # (the mean of
        # eight copies can differ from one in its last bit)


def test_identical_members_over_n_give_the_t_exponent_with_no_interval(tmp_path, client):
    """A deterministic graded profile swept over N, four copies a point: the exponent of
    median T against N is the fit through the exact E2 times (equal to the prediction
    beside it, to 1e-8), and its interval is left out with the reason, not shown with
    zero width; the table's beta intervals say they are slope ranges."""
    path = tmp_path / "same.toml"
    path.write_text(
        '[sweep]\nname = "same"\nmembers = 4\nseed = 1\n[base]\nlayers = 100\n'
        'width = 0.001\ndensity = 1500.0\npressure = 100.0\nmu_d = 0.3\nmu_s = 0.5\n'
        '[base.profile]\nkind = "graded"\nmean = 5.0\n[base.run]\nt_end = 100.0\nsamples = 31\n'
        'spacing = "log"\nt_first = 1e-4\n[grid]\nlayers = [100, 200, 400]\n')
    sw = sweep_mod.load_sweep(path)
    out, failures = sweep_mod.run(sw, tmp_path / "same.nc", client=client, history="test")
    assert not failures
    with xr.open_dataset(out) as ds:
        fits = fit.fit_dataset(ds.load(), fit.FitOptions(resamples=200))
    assert (fits.ci_method == "slope_range").all()
    np.testing.assert_allclose(fits.convergence_exponent.item(),
                               fits.convergence_exponent_predicted.item(), rtol=1e-8)
    for end in ("low", "high"):  # NaN everywhere, so left out (with the reason)
        assert f"convergence_exponent_ci_{end}" not in fits
        assert f"convergence_exponent_ci_{end}" in fits.attrs["omitted_variables"]
    assert "all the same" in fits.convergence_exponent_reason.item()
    table = tables.format_table(fits)
    assert "a = 1 [-, -]" in table and "no interval over members" in table
    assert "range [" in table and "not a confidence interval" in table


def test_e2_is_withheld_where_layer_1_is_not_faster_than_the_plates():
    """E2 assumes every layer moves faster than the plates: a graded channel whose slow
    end moves backwards (mean 0, velocities from -1/2 to 1/2) converges sooner than eq.
    (8) says, as the exact solver shows (by more than 10% at N = 100), so no E2 time is
    given there and the reason is; from mean 5 (the same spread, all forward) eq. (8)
    holds to 1e-10; with g < 0 layer 1 must stay forward until T."""
    import dvf
    from dvf import profiles
    from dvf.solvers import event
    from dvf.study import theory

    def scene(mean, gravity=0.0):
        return dvf.Scene.from_dict({
            "layers": 100, "width": 0.001, "density": 1500.0, "pressure": 100.0,
            "mu_d": 0.3, "mu_s": 0.5, "gravity": gravity,
            "profile": {"kind": "graded", "mean": mean},
            "run": {"t_end": 100.0, "samples": 2}})

    seeds = profiles.member_seeds(0, 1)
    for mean, holds in ((0.0, False), (5.0, True)):
        sc = scene(mean)
        T = event.solve(sc, sc.initial_velocities(1)).convergence_time[0]
        times, why = theory.e2_prediction(sc, seeds)
        formula = 1500.0 * 0.001 / (2 * 0.3 * 100.0) * 100 / 2  # sum of (v0_m - v0_1)
        assert (abs(T - formula) <= 1e-10 * formula) == holds
        if holds:
            assert why == "" and abs(times[0] - T) <= 1e-10 * T
        else:
            assert times is None and "layer 1 is not faster than the plates" in why
            assert T < 0.9 * formula
    # g < 0: layer 1 at 5 m/s slows by 0.5 m/s over T = 1.25 s (kept), by 6.25 (not)
    assert theory.e2_prediction(scene(5.0, -0.4), seeds)[1] == ""
    assert "in 1 of 1 members" in theory.e2_prediction(scene(5.0, -5.0), seeds)[1]


def test_growth_predictions_say_where_the_layers_or_mu_d_p_are_not_uniform():
    """E4 and E9 rest on the flow's scale invariance (uniform layers and mu_d P): on a
    tilted stack, whose weight loads the deeper interfaces, or with layers of several
    densities, the prediction is kept as the reference and the note says what departs
    from it, with the range; a uniform channel gets no note."""
    import dvf
    from dvf.study import theory

    base = {"layers": 50, "width": 0.001, "density": 1500.0, "pressure": 100.0,
            "mu_d": 0.3, "mu_s": 0.5, "profile": {"kind": "white", "mean": 5.0},
            "run": {"t_end": 1.0, "samples": 2}}
    assert theory.prediction_note(dvf.Scene.from_dict(base)) == ""
    tilted = dvf.Scene.from_dict({**base, "tilt": 30.0})
    note = theory.prediction_note(tilted)
    lo, hi = tilted.mu_d[1] * tilted.pressure[1], tilted.mu_d[49] * tilted.pressure[49]
    assert hi > 1.05 * lo  # the weight's load is not negligible here
    assert f"mu_d P runs from {lo:.3g} to {hi:.3g} Pa (the weight loads" in note
    assert theory.predictions(tilted, "extremal_plug_width")["beta_predicted"] == 2.0
    dense = dvf.Scene.from_dict({**base, "density": [1500.0] * 25 + [3000.0] * 25})
    assert "mass per area runs from 1.5 to 3 kg m-2" in theory.prediction_note(dense)
