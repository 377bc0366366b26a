"""Fits across layer counts: median convergence time against N, and beta at N -> infinity.

Where ``layers`` is swept, :func:`convergence_scaling` fits the exponent of
``median T`` against ``N`` (members resampled independently at each ``N``) and
:func:`finite_size` extrapolates the growth exponent to ``beta_inf`` from at
least :data:`FINITE_SIZE_MIN` layer counts.
"""

import itertools

import numpy as np
import xarray as xr

from .. import store
from .windows import bootstrap_interval, censored, censored_median


def _other_combos(sw):
    """The grid dimensions other than ``layers``, their shape, and every combination of
    their values with its index."""
    others = [d for d in sw.dims if d != "layers"]
    values = [sw.values[sw.dims.index(d)] for d in others]
    shape = tuple(len(v) for v in values)
    combos = [(tuple(v.index(c) for v, c in zip(values, combo)), dict(zip(others, combo)))
              for combo in itertools.product(*values)]
    return others, shape, combos


SCALING_VARS = {
    "convergence_exponent": ("exponent of median T against N", "1", "NaN unless 3 or "
                             "more N have less than half of their members censored"),
    "convergence_exponent_ci_low": ("T exponent interval, lower end", "1",
                                    "lower end of the interval of convergence_exponent"),
    "convergence_exponent_ci_high": ("T exponent interval, upper end", "1",
                                     "upper end of the interval of convergence_exponent"),
    "convergence_exponent_predicted": ("predicted exponent of T against N", "1",
                                       "the same exponent of the members' exact E2 times "
                                       "(graded channels, eq. 8) over the same N"),
}


#: finite-size extrapolation of beta over the swept layer counts
FINITE_SIZE_VARS = {
    "beta_inf": ("beta extrapolated to infinite N", "1", "fit of beta(N) = beta_inf + "
                 "a N^-omega; NaN unless 4 or more N have a beta with an interval"),
    "beta_inf_ci_low": ("beta_inf interval, lower end", "1",
                        "lower end of the interval of beta_inf"),
    "beta_inf_ci_high": ("beta_inf interval, upper end", "1",
                         "upper end of the interval of beta_inf"),
    "beta_inf_omega": ("correction exponent omega", "1",
                       "the correction exponent omega of the beta_inf fit"),
    "beta_inf_predicted": ("predicted beta_inf", "1", "the prediction beta_inf is set beside"),
    "beta_inf_consistent": ("beta_inf consistent with prediction", None,
                            "whether the interval of beta_inf contains the prediction"),
}



def _layer_arrays(ds, others, cols, reasons, long_names):
    """Variables over the other grid keys from ``cols`` (numbers) and ``reasons`` (text)."""
    coords = {k: ds[k] for k in others}
    out = {name: xr.DataArray(col, dims=tuple(others), coords=coords,
                              attrs=store.attrs(*long_names[name]))
           for name, col in cols.items()}
    for name, (col, meta) in reasons.items():
        out[name] = xr.DataArray(col.astype(str), dims=tuple(others), coords=coords,
                                 attrs=store.attrs(*meta))
    return out


def convergence_scaling(ds, sw, opts, fits):
    """Exponent of median T against N for every combination of the other grid keys.

    It needs at least three N whose median is known (less than half the members not
    converged by ``t_end``); otherwise it is NaN and ``convergence_exponent_reason``
    says why. On graded channels the same exponent of the members' exact E2 times
    (eq. 8) over the same N is set beside it (``convergence_exponent_predicted``,
    from the per-point medians ``convergence_time_predicted`` of ``fits``): the
    expectation is not exactly linear in N.
    """
    if "layers" not in sw.dims or len(sw.values[sw.dims.index("layers")]) < 2:
        return {}
    others, shape, combos = _other_combos(sw)
    cols = {name: np.full(shape, np.nan) for name in SCALING_VARS}
    reason = np.full(shape, "", dtype=object)
    layer_values = sw.values[sw.dims.index("layers")]
    for at, sel in combos:
        sub = ds.sel(sel) if sel else ds
        ns, samples, predicted = [], [], []
        expected = (fits.sel(sel) if sel else fits)["convergence_time_predicted"]
        for n in layer_values:
            T = sub["convergence_time"].sel(layers=n).values
            if T.size >= 2 and np.isfinite(censored_median(T)):
                ns.append(n)
                samples.append(censored(T))
                predicted.append(float(expected.sel(layers=n)))
        if len(ns) < 3:
            single = sum(sub["convergence_time"].sel(layers=n).size < 2 for n in layer_values)
            reason[at] = (f"{len(ns)} of {len(layer_values)} layer counts have a median T "
                          "of two or more members, less than half censored: 3 are needed"
                          + (f" ({single} have a single member)" if single else ""))
            continue
        ln = np.log(np.asarray(ns, float))

        def slope(*s, axis=-1):
            med = np.log([np.median(x) for x in s])
            return np.polyfit(ln, med, 1)[0] if np.all(np.isfinite(med)) else np.nan

        if all(np.all(x == x[0]) for x in samples):
            # a deterministic profile: resampling members changes nothing, and a
            # zero-width interval would read as certainty about the scaling itself
            lo = hi = np.nan
            reason[at] = ("the members are all the same at every N (a deterministic "
                          "profile): no interval over members")
        else:
            lo, hi, _ = bootstrap_interval(slope, tuple(samples), opts, allow_inf=True)
        cols["convergence_exponent"][at] = slope(*samples)
        cols["convergence_exponent_ci_low"][at] = lo
        cols["convergence_exponent_ci_high"][at] = hi
        if np.all(np.isfinite(predicted)):
            cols["convergence_exponent_predicted"][at] = np.polyfit(ln, np.log(predicted), 1)[0]
    return _layer_arrays(ds, others, cols, {"convergence_exponent_reason": (
        reason, ("why the T exponent or its CI is missing", None,
                 "why convergence_exponent or its interval is NaN; '' where neither is"))},
        SCALING_VARS)


#: layer counts beta_inf needs: one more than its parameters
FINITE_SIZE_MIN = 4


def _finite_size_fit(ns, beta, sigma):
    """``(beta_inf, omega)`` of ``beta(N) = beta_inf + a N^-omega`` for every row of
    ``beta`` (rows, N): least squares weighted by ``1/sigma^2``, omega profiled over
    [0.1, 2] (the fit is linear in beta for each omega: one pseudo-inverse each)."""
    beta = np.atleast_2d(beta)
    w = 1.0 / sigma
    omegas = np.geomspace(0.1, 2.0, 40)
    best_chi2 = np.full(beta.shape[0], np.inf)
    best = np.full((2, beta.shape[0]), np.nan)
    for omega in omegas:
        design = np.stack([np.ones_like(ns), ns ** -omega], axis=1) * w[:, None]
        coef = np.linalg.pinv(design) @ (beta * w).T  # (2, rows)
        chi2 = np.sum((design @ coef - (beta * w).T) ** 2, axis=0)
        better = chi2 < best_chi2 - 1e-12
        best_chi2 = np.where(better, chi2, best_chi2)
        best[0] = np.where(better, coef[0], best[0])
        best[1] = np.where(better, omega, best[1])
    return best[0], best[1]


def finite_size(fits, sw, opts, draws=2000):
    """``beta_inf``: beta extrapolated to infinite N over the swept layer counts.

    ``beta(N) = beta_inf + a N^-omega`` is fitted to the betas of every N that has one
    with an interval (least squares weighted by the intervals' half-widths, omega
    profiled over [0.1, 2]). Its interval is a parametric bootstrap: each beta drawn
    from a normal of its interval's half-width / z, the fit (omega included) redone,
    ``draws`` times, and the percentiles taken. It needs at least
    :data:`FINITE_SIZE_MIN` N; otherwise NaN, and ``beta_inf_reason`` says why.
    """
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    if "layers" not in sw.dims:
        return {}
    others, shape, combos = _other_combos(sw)
    cols = {name: np.full(shape, np.nan) for name in FINITE_SIZE_VARS}
    reason = np.full(shape, "", dtype=object)
    z = stats.norm.ppf(0.5 + opts.confidence / 2)
    rng = np.random.default_rng(opts.seed + 2)
    for at, sel in combos:
        sub = fits.sel(sel) if sel else fits
        ns = sub["layers"].values.astype(float)
        beta = sub["beta"].values
        sigma = 0.5 * (sub["beta_ci_high"].values - sub["beta_ci_low"].values) / z
        pred = sub["beta_predicted"].values
        ok = np.isfinite(beta) & np.isfinite(sigma) & (sigma > 0)
        if ok.sum() < FINITE_SIZE_MIN:
            reason[at] = (f"{int(ok.sum())} layer count(s) have a beta with an interval: "
                          f"{FINITE_SIZE_MIN} are needed (beta_inf, a and omega are three "
                          "parameters: through three points the fit is exact and its "
                          "interval says nothing)")
            continue
        ns, beta, sigma = ns[ok], beta[ok], sigma[ok]
        b_inf, omega = (x[0] for x in _finite_size_fit(ns, beta, sigma))
        sims = _finite_size_fit(ns, beta + sigma * rng.standard_normal((draws, beta.size)),
                                sigma)[0]
        lo, hi = np.percentile(sims, [50 * (1 - opts.confidence), 50 * (1 + opts.confidence)])
        cols["beta_inf"][at], cols["beta_inf_omega"][at] = b_inf, omega
        cols["beta_inf_ci_low"][at], cols["beta_inf_ci_high"][at] = lo, hi
        p = pred[ok]
        if np.all(np.isfinite(p)) and np.ptp(p) == 0:
            cols["beta_inf_predicted"][at] = p[0]
            cols["beta_inf_consistent"][at] = float(lo <= p[0] <= hi)
    return _layer_arrays(fits, others, cols, {"beta_inf_reason": (
        reason, ("why beta_inf is NaN", None, "'' where it is not"))}, FINITE_SIZE_VARS)