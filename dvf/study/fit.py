"""Fits of sweep datasets: plug-growth exponents and convergence times, with intervals.

For every grid point of a ``dvf sweep`` dataset:

* **Growth exponent** ``beta`` of a length ``y`` (in layers) against time: the
  ensemble mean ``ybar(t)`` (members without that length at a time, e.g. no
  extremal plug, are left out at that time) is fitted as
  ``log ybar = log a + beta log t`` by least squares over a window of output
  times. The window is either given or found: among the times where
  ``ybar >= lattice`` layers (away from the lattice scale) and
  ``ybar <= saturation * N`` (away from the system size), from the time of
  its smallest value on (where growth starts: the spacing of extremal plugs
  first falls while plugs nucleate), the longest run of
  at least ``min_points`` consecutive times whose local slopes (a least-squares
  slope over 5 neighbouring points) stay within ``slope_tolerance * |median|``
  of their median. If no run is that flat, the longest admissible run is used
  and ``window_flat`` is 0: the number is then an effective slope, not a
  scaling exponent. The interval is a bootstrap over members (BCa,
  :func:`scipy.stats.bootstrap`, window held fixed); with a single member (a
  deterministic profile) it is the least-squares interval from the residual
  scatter (Student t), and ``ci_method`` says which.
* **Convergence time** ``T`` (first time the stack is one cluster): the median
  over all members, those not converged by ``t_end`` counting as later than
  any that did (so it is unbiased while fewer than half are censored, NaN
  otherwise), with a bootstrap interval; mean and standard deviation of the
  converged members; the fraction that did not converge. Where ``layers`` is
  swept, the exponent of ``median T`` against ``N`` over the ``N`` with a
  median, with a bootstrap interval (members resampled independently at each
  ``N``).
* **Theory beside measurement** (physics.md section 4): ``beta_predicted`` for
  extremal plugs on parabola profiles (E4: ``1/(p+1)``) and self-affine
  profiles (E9: ``1/(1+H)``; white noise ``H = -1/2``, random walk ``1/2``,
  ``fbm`` its ``hurst``); on quadratic maxima the prefactor ``w^3/t``
  (m^3 s^-1, exponent fixed at 1/3) against ``12 lambda / C`` (asymmetric:
  ``3 lambda (C_l^-1/2 + C_r^-1/2)^2``) and the paper's ``2 lambda / (3 C)``;
  on graded profiles in a channel every member's ``T`` against eq. (8) of E2,
  recomputed from its seed; on an incline from rest (E8) the depth ``k*`` and
  the layers that go first, ``floor(k*) + 1`` with the ``shallowest`` rule
  (the paper's eq. 9: ``ceil(k*)``), against the top cluster at the first
  output time when the sweep kept velocities.
"""

import itertools
import json
import warnings
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .. import __version__, profiles, store
from ..errors import InputError
from . import theory
from .sweep import grid_of

#: lengths that can be fitted: name -> long name (all in layers)
LENGTHS = {
    "extremal_plug_width": "mean width of extremal plugs",
    "max_plug_width": "width of the widest plug",
    "extremal_plug_spacing": "mean spacing of extremal plugs, N / extremal_plug_count",
}

#: variables of the fits dataset: name -> (long_name, units)
FIT_VARS = {
    "beta": ("growth exponent of the fitted length against time", "1"),
    "beta_ci_low": ("lower end of the interval of beta", "1"),
    "beta_ci_high": ("upper end of the interval of beta", "1"),
    "beta_residual_std": ("standard deviation of the log-log fit residuals", "1"),
    "beta_predicted": ("exponent predicted by physics.md (NaN: no prediction)", "1"),
    "window_start": ("first output time of the fit window", "s"),
    "window_end": ("last output time of the fit window", "s"),
    "window_points": ("output times in the fit window", "1"),
    "window_flat": ("1 if the local slopes are flat within tolerance in the window", "1"),
    "members_used": ("members in the fit", "1"),
    "prefactor": ("measured w^3/t of the plug at a quadratic maximum (exponent 1/3)", "m3 s-1"),
    "prefactor_ci_low": ("lower end of the interval of the prefactor", "m3 s-1"),
    "prefactor_ci_high": ("upper end of the interval of the prefactor", "m3 s-1"),
    "prefactor_predicted": ("12 lambda / C (physics.md E4)", "m3 s-1"),
    "prefactor_paper": ("the paper's eq. (15): 2 lambda / (3 C)", "m3 s-1"),
    "convergence_time_median": ("median time to a single cluster; members not converged "
                                "by t_end count as later (NaN if half or more)", "s"),
    "convergence_time_ci_low": ("lower end of the interval of the median", "s"),
    "convergence_time_ci_high": ("upper end of the interval of the median", "s"),
    "convergence_time_mean": ("mean time to a single cluster (converged members)", "s"),
    "convergence_time_std": ("standard deviation of the convergence time", "s"),
    "nonconverged_fraction": ("fraction of members not one cluster by t_end", "1"),
    "onset_layers": ("layers of the top cluster at the first output time after 0 "
                     "(incline from rest; needs velocity in the sweep)", "1"),
    "onset_layers_predicted": ("physics.md E8: floor(k*) + 1 (shallowest rule), N (ratio "
                               "rule, rigid plug), 0 if the stack holds", "1"),
    "onset_layers_paper": ("the paper's eq. (9), n >= k*: ceil(k*)", "1"),
    "onset_rest_holds": ("1 if the stack below the first plug holds (physics.md E8); "
                         "else it breaks too and the top cluster grows", "1"),
    "critical_depth": ("k* = mu_s P / (rho g d (cos a - mu_s sin a)), in layers "
                       "(inf: every depth holds)", "1"),
    "convergence_time_predicted": ("median of the members' E2 times, eq. (8)", "s"),
    "convergence_time_max_rel_error": ("largest |T - T_E2| / T_E2 over members", "1"),
}

SCALING_VARS = {
    "convergence_exponent": ("exponent of the median convergence time against N", "1"),
    "convergence_exponent_ci_low": ("lower end of its interval", "1"),
    "convergence_exponent_ci_high": ("upper end of its interval", "1"),
}


@dataclass
class FitOptions:
    """Options of :func:`fit_dataset` (defaults in brackets in the CLI help)."""

    observable: str = "extremal_plug_width"
    window: tuple = None  # (t_start, t_end) in s, or None to find it
    confidence: float = 0.95
    resamples: int = 2000
    slope_tolerance: float = 0.15
    min_points: int = 5
    lattice: float = 3.0
    saturation: float = 0.25
    seed: int = 0

    def check(self):
        if self.observable not in LENGTHS:
            raise InputError("observable", f"unknown length {self.observable!r}; one of "
                             f"{', '.join(LENGTHS)}")
        if not 0.0 < self.confidence < 1.0:
            raise InputError("confidence", f"must be in (0, 1), got {self.confidence}")
        if self.window is not None:
            lo, hi = self.window
            if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
                raise InputError("window", f"must be 0 < start < end, got {lo}, {hi}")
        if self.resamples < 100:
            raise InputError("resamples", f"must be >= 100, got {self.resamples}")
        if self.min_points < 3:
            raise InputError("min_points", f"must be >= 3, got {self.min_points}")


def lengths(ds, observable, layers):
    """The length ``observable`` of every member on the time grid, in layers (NaN: none)."""
    if observable == "extremal_plug_spacing":
        if "extremal_plug_count" not in ds:
            raise InputError("observable", "extremal_plug_spacing needs extremal_plug_count "
                             "in the dataset")
        count = ds["extremal_plug_count"].astype(float)
        return (layers / count.where(count > 0)).values
    if observable not in ds:
        raise InputError("observable", f"{observable} is not in the dataset (kept "
                         "observables: see the sweep's [output] table)")
    return ds[observable].astype(float).values


def ensemble_mean(y):
    """Mean over members (axis 0) ignoring NaN; NaN where no member has a value."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(y, axis=0)


def local_slopes(t, ybar, span=2):
    """d log ybar / d log t at every time: least-squares slope over ``t[k-span..k+span]``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lt, ly = np.log(t), np.log(ybar)
    out = np.full(t.size, np.nan)
    for k in range(t.size):
        sel = slice(max(0, k - span), min(t.size, k + span + 1))
        x, y = lt[sel], ly[sel]
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.sum() >= 3:
            out[k] = np.polyfit(x[ok], y[ok], 1)[0]
    return out


def find_window(t, ybar, layers, opts):
    """``(first, last, flat)`` indices of the fit window (inclusive); (-1, -1, False) if none."""
    ok = (t > 0) & np.isfinite(ybar) & (ybar >= opts.lattice) & (ybar <= opts.saturation * layers)
    if opts.window is not None:
        sel = np.nonzero(ok & (t >= opts.window[0]) & (t <= opts.window[1]))[0]
        if sel.size < 3:
            return -1, -1, False
        return int(sel[0]), int(sel[-1]), True
    finite = np.nonzero(np.isfinite(ybar))[0]
    if finite.size:  # growth starts at the smallest value (e.g. after plugs nucleate)
        ok &= np.arange(t.size) >= finite[np.argmin(ybar[finite])]
    slopes = local_slopes(t, ybar)
    runs = []  # maximal runs of admissible times
    k = 0
    while k < t.size:
        if ok[k]:
            j = k
            while j + 1 < t.size and ok[j + 1]:
                j += 1
            runs.append((k, j))
            k = j + 1
        else:
            k += 1
    best = None
    for a, b in runs:
        for i in range(a, b + 1):
            for j in range(b, i + opts.min_points - 2, -1):
                if best is not None and j - i <= best[1] - best[0]:
                    break
                s = slopes[i:j + 1]
                if not np.all(np.isfinite(s)):
                    continue
                med = np.median(s)
                if np.max(np.abs(s - med)) <= opts.slope_tolerance * max(abs(med), 1e-3):
                    best = (i, j)
                    break
    if best is not None:
        return best[0], best[1], True
    longest = max(runs, key=lambda r: r[1] - r[0], default=None)
    if longest is None or longest[1] - longest[0] + 1 < 3:
        return -1, -1, False
    return longest[0], longest[1], False


def _slope(lt, ly):
    ok = np.isfinite(ly)
    if ok.sum() < 2:
        return np.nan
    return np.polyfit(lt[ok], ly[ok], 1)[0]


def _ols_interval(x, y, confidence):
    """Least-squares slope, its Student-t interval and the residual std."""
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    res = stats.linregress(x, y)
    dof = x.size - 2
    resid = y - (res.intercept + res.slope * x)
    half = stats.t.ppf(0.5 + confidence / 2, dof) * res.stderr if dof > 0 else np.nan
    return res.slope, res.slope - half, res.slope + half, float(np.std(resid, ddof=min(2, dof)))


def _interval(statistic, samples, opts, allow_inf=False):
    """Bootstrap interval of ``statistic(*samples)`` (each sample resampled on its own):
    BCa, or percentile where BCa fails; with ``allow_inf`` an end may be +-inf (e.g. a
    median beyond ``t_end``). Returns ``(low, high, method)``."""
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = stats.bootstrap(samples, statistic, vectorized=False,
                                  confidence_level=opts.confidence, n_resamples=opts.resamples,
                                  method=method, rng=np.random.default_rng(opts.seed))
        lo, hi = res.confidence_interval
        if (np.isfinite(lo) and np.isfinite(hi)) or (
                allow_inf and method == "percentile" and not (np.isnan(lo) or np.isnan(hi))):
            return float(lo), float(hi), method.lower()
    return np.nan, np.nan, "none"


def _bootstrap(statistic, n, opts, allow_inf=False):
    """:func:`_interval` of ``statistic(indices)`` over ``n`` members resampled."""
    return _interval(lambda i: statistic(i.astype(int)), (np.arange(n),), opts, allow_inf)


def fit_growth(t, y, layers, opts):
    """Exponent fit of one grid point; ``y`` is (members, time) in layers."""
    out = {"beta": np.nan, "beta_ci_low": np.nan, "beta_ci_high": np.nan,
           "beta_residual_std": np.nan, "window_start": np.nan, "window_end": np.nan,
           "window_points": 0, "window_flat": 0, "members_used": 0, "ci_method": "none"}
    ybar = ensemble_mean(y)
    i, j, flat = find_window(t, ybar, layers, opts)
    if i < 0:
        return out, (i, j)
    win = slice(i, j + 1)
    lt = np.log(t[win])
    used = np.any(np.isfinite(y[:, win]), axis=1)
    yw = y[used][:, win]
    beta, lo, hi, rstd = _ols_interval(lt, np.log(ybar[win]), opts.confidence)
    method = "ols"
    if yw.shape[0] >= 2 and np.ptp(yw[np.isfinite(yw)]) > 0:
        lo, hi, method = _bootstrap(lambda k: _slope(lt, np.log(ensemble_mean(yw[k]))),
                                    yw.shape[0], opts)
    out.update(beta=beta, beta_ci_low=lo, beta_ci_high=hi, beta_residual_std=rstd,
               window_start=t[i], window_end=t[j], window_points=j - i + 1,
               window_flat=int(flat), members_used=int(used.sum()), ci_method=method)
    return out, (i, j)


def fit_prefactor(t, y, width, window, opts):
    """``w^3/t`` (m^3/s) over the window with the exponent fixed at 1/3, and its interval."""
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    i, j = window
    win = slice(i, j + 1)
    yw = y[:, win]
    yw = yw[np.any(np.isfinite(yw), axis=1)]
    tw = t[win]

    def log_k(rows):
        w = ensemble_mean(rows) * width
        return np.nanmean(3.0 * np.log(w) - np.log(tw))

    est = np.exp(log_k(yw))
    if yw.shape[0] >= 2:
        lo, hi, _ = _bootstrap(lambda k: log_k(yw[k]), yw.shape[0], opts)
    else:
        vals = 3.0 * np.log(ensemble_mean(yw) * width) - np.log(tw)
        vals = vals[np.isfinite(vals)]
        half = (stats.t.ppf(0.5 + opts.confidence / 2, vals.size - 1)
                * np.std(vals, ddof=1) / np.sqrt(vals.size)) if vals.size > 1 else np.nan
        lo, hi = np.log(est) - half, np.log(est) + half
    return est, float(np.exp(lo)), float(np.exp(hi))


def _censored(T):
    """Convergence times with the members that did not converge by ``t_end`` at +inf."""
    return np.where(np.isfinite(T), T, np.inf)


def censored_median(T):
    """Median over all members, non-converged ones counting as later than any converged
    one; NaN if half or more did not converge (the median is then beyond ``t_end``)."""
    med = np.median(_censored(T))
    return float(med) if np.isfinite(med) else np.nan


def convergence_stats(T, opts):
    """Median of all members' convergence times (non-converged ones count as later than
    ``t_end``) with its bootstrap interval; mean and std of the converged ones; the
    non-converged fraction. An interval end beyond ``t_end`` is +inf."""
    conv = T[np.isfinite(T)]
    out = {"convergence_time_median": censored_median(T), "convergence_time_ci_low": np.nan,
           "convergence_time_ci_high": np.nan, "convergence_time_mean": np.nan,
           "convergence_time_std": np.nan,
           "nonconverged_fraction": 1.0 - conv.size / T.size if T.size else np.nan}
    if conv.size:
        out["convergence_time_mean"] = float(np.mean(conv))
        if conv.size > 1:
            out["convergence_time_std"] = float(np.std(conv, ddof=1))
    full = _censored(T)
    if np.isfinite(out["convergence_time_median"]) and T.size >= 2 and np.ptp(conv) > 0:
        lo, hi, _ = _bootstrap(lambda k: np.median(full[k]), T.size, opts, allow_inf=True)
        out.update(convergence_time_ci_low=lo, convergence_time_ci_high=hi)
    return out


def fit_dataset(ds, opts=None, progress=None):
    """Fit every grid point of a sweep dataset; returns the fits as an ``xarray.Dataset``.

    ``progress(done, total)`` is called after each grid point.
    """
    opts = opts or FitOptions()
    opts.check()
    sw = grid_of(ds)
    t = ds["time"].values
    shape = sw.shape
    cols = {name: np.full(shape, np.nan) for name in FIT_VARS}
    method = np.full(shape, "none", dtype=object)
    points = sw.points()
    for p, point in enumerate(points):
        at = np.unravel_index(p, shape) if shape else ()
        sel = dict(zip(sw.keys, point))
        sub = ds.sel(sel) if sel else ds
        scene = sw.scene(p)
        y = lengths(sub, opts.observable, scene.layers)
        growth, window = fit_growth(t, y, scene.layers, opts)
        row = dict(growth)
        method[at] = row.pop("ci_method")
        row.update(theory.predictions(scene, opts.observable))
        if np.isfinite(row["prefactor_predicted"]) and window[0] >= 0:
            k, lo, hi = fit_prefactor(t, y, scene.width, window, opts)
            row.update(prefactor=k, prefactor_ci_low=lo, prefactor_ci_high=hi)
        T = sub["convergence_time"].values
        row.update(convergence_stats(T, opts))
        members = sub["member"].values
        point = sw.point_index(p)
        pred = theory.e2_times(scene, [profiles.member_seeds(sw.seed, 1, int(k), point)[0]
                                       for k in members])
        if pred is not None:
            row["convergence_time_predicted"] = float(np.median(pred))
            row["convergence_time_max_rel_error"] = float(np.nanmax(np.abs(T - pred) / pred))
        onset = theory.incline_onset(scene)
        if onset is not None:
            row.update(critical_depth=onset[0], onset_layers_predicted=onset[1],
                       onset_layers_paper=onset[2], onset_rest_holds=onset[3])
            first = np.nonzero(t > 0)[0]
            if "velocity" in sub and first.size:
                v = sub["velocity"].isel(member=0, time=first[0]).values[: scene.layers]
                row["onset_layers"] = theory.top_cluster(v)
        for name, value in row.items():
            cols[name][at] = value
        if progress is not None:
            progress(p + 1, len(points))
    dims = tuple(sw.keys)
    coords = {key: ds[key] for key in sw.keys}
    data = {name: (dims, cols[name], {"long_name": FIT_VARS[name][0], "units": FIT_VARS[name][1]})
            for name in FIT_VARS}
    data["ci_method"] = (dims, method.astype(str),
                         {"long_name": "how the beta interval was made: bca / percentile "
                          "(bootstrap over members), ols (residual scatter, one member)"})
    fits = xr.Dataset(data, coords=coords)
    fits.update(convergence_scaling(ds, sw, opts))
    fits.attrs = {
        "title": f"dvf fits of sweep {sw.name}", "Conventions": store.CONVENTIONS,
        "source": store.SOURCE, "dvf_version": __version__,
        "observable": opts.observable, "observable_long_name": LENGTHS[opts.observable],
        "confidence": opts.confidence, "resamples": opts.resamples,
        "options": json.dumps({k: v for k, v in vars(opts).items()}),
        "sweep": sw.text, "sweep_sha256": sw.digest,
        "dataset_history": ds.attrs.get("history", ""),
    }
    return fits


def convergence_scaling(ds, sw, opts):
    """Exponent of median T against N for every combination of the other grid keys."""
    if "layers" not in sw.keys or len(sw.values[sw.keys.index("layers")]) < 2:
        return {}
    others = [k for k in sw.keys if k != "layers"]
    shape = tuple(len(sw.values[sw.keys.index(k)]) for k in others)
    cols = {name: np.full(shape, np.nan) for name in SCALING_VARS}
    for combo in itertools.product(*[sw.values[sw.keys.index(k)] for k in others]):
        at = tuple(sw.values[sw.keys.index(k)].index(v) for k, v in zip(others, combo))
        sub = ds.sel(dict(zip(others, combo))) if others else ds
        ns, samples = [], []
        for n in sw.values[sw.keys.index("layers")]:
            T = sub["convergence_time"].sel(layers=n).values
            if T.size >= 2 and np.isfinite(censored_median(T)):
                ns.append(n)
                samples.append(_censored(T))
        if len(ns) < 2:
            continue
        ln = np.log(np.asarray(ns, float))

        def slope(*s, axis=-1):
            med = np.log([np.median(x) for x in s])
            return np.polyfit(ln, med, 1)[0] if np.all(np.isfinite(med)) else np.nan

        est = slope(*samples)
        lo, hi, _ = _interval(slope, tuple(samples), opts, allow_inf=True)
        cols["convergence_exponent"][at] = est
        cols["convergence_exponent_ci_low"][at] = lo
        cols["convergence_exponent_ci_high"][at] = hi
    coords = {k: ds[k] for k in others}
    return {name: xr.DataArray(cols[name], dims=tuple(others), coords=coords,
                               attrs={"long_name": SCALING_VARS[name][0],
                                      "units": SCALING_VARS[name][1]})
            for name in SCALING_VARS}


def fmt(x, digits=4):
    if isinstance(x, str):
        return x
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def table_rows(fits):
    """One dict per grid point: the grid values and the main fitted numbers."""
    keys = [d for d in fits["beta"].dims]
    rows = []
    for point in itertools.product(*[fits[k].values.tolist() for k in keys]):
        sub = fits.sel(dict(zip(keys, point))) if keys else fits
        row = {k: v for k, v in zip(keys, point)}
        for name in ("beta", "beta_ci_low", "beta_ci_high", "beta_predicted", "window_start",
                     "window_end", "window_flat", "members_used", "prefactor",
                     "prefactor_ci_low", "prefactor_ci_high", "prefactor_predicted",
                     "prefactor_paper", "convergence_time_median", "convergence_time_ci_low",
                     "convergence_time_ci_high", "nonconverged_fraction",
                     "convergence_time_predicted", "convergence_time_max_rel_error",
                     "critical_depth", "onset_layers", "onset_layers_predicted",
                     "onset_layers_paper", "onset_rest_holds"):
            row[name] = sub[name].item()
        row["ci_method"] = str(sub["ci_method"].item())
        rows.append(row)
    return rows


def format_table(fits):
    """A plain-text table of every grid point's fitted numbers."""
    conf = int(round(100 * float(fits.attrs.get("confidence", 0.95))))
    keys = list(fits["beta"].dims)
    head = keys + ["beta", f"{conf}% interval", "predicted", "window (s)", "members",
                   "T median (s)", f"{conf}% interval", "not conv."]
    lines = []
    for r in table_rows(fits):
        flat = "" if r["window_flat"] else " (not flat)"
        lines.append([str(r[k]) for k in keys] + [
            fmt(r["beta"]), f"[{fmt(r['beta_ci_low'])}, {fmt(r['beta_ci_high'])}]",
            fmt(r["beta_predicted"]),
            f"{fmt(r['window_start'], 3)} - {fmt(r['window_end'], 3)}{flat}",
            str(int(r["members_used"])), fmt(r["convergence_time_median"]),
            f"[{fmt(r['convergence_time_ci_low'])}, {fmt(r['convergence_time_ci_high'])}]",
            fmt(r["nonconverged_fraction"], 3)])
    widths = [max(len(h), *(len(line[i]) for line in lines)) if lines else len(h)
              for i, h in enumerate(head)]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths))]
    out += ["  ".join(c.ljust(w) for c, w in zip(line, widths)) for line in lines]
    if "convergence_exponent" in fits:
        ce = fits["convergence_exponent"]
        for point in itertools.product(*[fits[k].values.tolist() for k in ce.dims]):
            sel = dict(zip(ce.dims, point))
            where = ", ".join(f"{k} = {v}" for k, v in sel.items())
            out.append(f"median T ~ N^a{' at ' + where if where else ''}: a = "
                       f"{fmt(ce.sel(sel).item())} [{fmt(fits['convergence_exponent_ci_low'].sel(sel).item())}, "
                       f"{fmt(fits['convergence_exponent_ci_high'].sel(sel).item())}]")
    return "\n".join(out)
