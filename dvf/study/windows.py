"""Fit windows and intervals: the growth exponent of one grid point, and its convergence time.

The ensemble mean ``ybar(t)`` of a length (members without it at a time left
out there) is fitted as ``log ybar = log a + beta log t`` by least squares over
a window of output times, given or found (:class:`Windows` for ensembles,
Lepski's rule anchored at a late end; :func:`find_window` for one member). The
interval is a bootstrap over members (BCa, :func:`scipy.stats.bootstrap`) with
the window chosen anew on every resample; with a single member, or members that
are all the same, it is the range of the local slopes over the window
(``ci_method = "slope_range"``). The convergence time's median treats members
not converged by ``t_end`` as later than any that did (:func:`censored_median`).
"""

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..jit import jit


#: lengths that can be fitted: name -> long name (all in layers)
LENGTHS = {
    "extremal_plug_width": "mean width of extremal plugs",
    "max_plug_width": "width of the widest plug",
    "extremal_plug_spacing": "mean spacing of extremal plugs, N / extremal_plug_count",
}


#: the window rule in words, written into every fits file
WINDOW_RULE = (
    "admissible times: lattice <= mean length <= saturation * N, from the time of the "
    "smallest mean on; ensembles: Lepski's rule anchored at the last admissible time "
    "(windows grow back from it; a window is accepted while its log-log slope lies within "
    "slope_z bootstrap standard errors of every shorter accepted window's slope; the "
    "longest accepted is used), chosen anew in every bootstrap resample; one member: the "
    "longest run whose local slopes lie in a band of slope_tolerance * |median slope|")


@dataclass
class FitOptions:
    """Options of :func:`fit_dataset` (defaults in brackets in the CLI help)."""

    observable: str = "extremal_plug_width"
    window: tuple = None  # (t_start, t_end) in s, or None to find it
    confidence: float = 0.95
    resamples: int = 2000
    slope_tolerance: float = 0.15  # one member: the slopes' band, relative to their median
    slope_z: float = 1.0  # ensembles: Lepski's band, in standard errors of the slopes
    error_resamples: int = 200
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
        if not 0.0 < self.saturation <= 1.0:
            raise InputError("saturation", f"must be in (0, 1], got {self.saturation}")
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
    """d log ybar / d log t at every time: least-squares slope over ``t[k-span..k+span]``
    (NaN where fewer than 3 of those points have a value). ``ybar`` may be 2-D
    (resamples, time): the slopes of every row at once."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lt, ly = np.log(t), np.log(ybar)
    ly = np.atleast_2d(ly)
    out = np.full(ly.shape, np.nan)
    for k in range(t.size):
        sel = slice(max(0, k - span), min(t.size, k + span + 1))
        x = lt[sel]
        y = ly[:, sel]
        ok = np.isfinite(y) & np.isfinite(x)
        n = ok.sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            xm = np.where(ok, x, 0.0).sum(axis=1) / n
            ym = np.where(ok, y, 0.0).sum(axis=1) / n
            dx = np.where(ok, x - xm[:, None], 0.0)
            dy = np.where(ok, y - ym[:, None], 0.0)
            slope = (dx * dy).sum(axis=1) / (dx * dx).sum(axis=1)
        out[:, k] = np.where(n >= 3, slope, np.nan)
    return out[0] if np.ndim(ybar) == 1 else out


def admissible(t, ybar, layers, opts):
    """Times a window may use: ``lattice <= ybar <= saturation * N``, from the time of the
    smallest value on (growth starts there: e.g. the spacing of extremal plugs first falls
    while plugs nucleate)."""
    with np.errstate(invalid="ignore"):
        ok = (t > 0) & np.isfinite(ybar) & (ybar >= opts.lattice) & (ybar <= opts.saturation * layers)
    finite = np.nonzero(np.isfinite(ybar))[0]
    if finite.size:
        ok &= np.arange(t.size) >= finite[np.argmin(ybar[finite])]
    return ok


@jit
def _longest_band(ok, lo, hi, min_points):
    """The longest run ``[i, j]`` of admissible times (latest if tied) whose bands
    ``[lo_k, hi_k]`` share a common value, of at least ``min_points``; else ``(-1, -1)``."""
    n = ok.shape[0]
    bi, bj = -1, -1
    for i in range(n):
        if not (ok[i] and np.isfinite(lo[i]) and np.isfinite(hi[i])):
            continue
        top, bottom = lo[i], hi[i]
        j = i
        while j + 1 < n and ok[j + 1] and np.isfinite(lo[j + 1]) and np.isfinite(hi[j + 1]):
            top, bottom = max(top, lo[j + 1]), min(bottom, hi[j + 1])
            if top > bottom:
                break
            j += 1
        if j - i + 1 >= min_points and (bi < 0 or j - i >= bj - bi):
            bi, bj = i, j
    return bi, bj


class Windows:
    """The window rule of an ensemble: Lepski's rule, anchored at a late end.

    Candidates are the windows ``[i, J]`` of at least ``min_points`` admissible times
    (:func:`admissible` of the whole ensemble's mean). For one end ``J`` the windows
    grow back from it, towards the crossover at early times: each window's slope of
    ``log ybar`` on ``log t`` is linear in ``log ybar`` (one matrix), its standard
    error comes from a bootstrap of the members (``opts.error_resamples``), and going
    from the shortest window to longer ones a window is accepted while its slope lies
    within ``slope_z`` standard errors of the slope of every shorter accepted window.
    Bias from the crossover is so kept below the statistical error of the shorter
    windows. The end is the latest whose longest accepted window is longer than the
    shortest (flat); ends where the curve bends into saturation accept none. With no
    flat end the latest end's shortest window is used, marked not flat. The same
    rule, with the same standard errors, picks the window of every bootstrap
    resample, so the interval carries the window's choice.
    """

    def __init__(self, t, y, layers, opts):
        self.opts = opts
        ybar = ensemble_mean(y)
        ok = admissible(t, ybar, layers, opts)
        x = np.log(np.where(t > 0, t, 1.0))
        self.groups = []  # per end, latest first: (first row, rows) into spans
        spans = []
        for end in range(t.size - 1, -1, -1):
            if not ok[end]:
                continue
            i = end
            while i - 1 >= 0 and ok[i - 1]:
                i -= 1
            starts = list(range(end - opts.min_points + 1, i - 1, -1))  # shortest first
            if starts:
                self.groups.append((len(spans), len(starts)))
                spans += [(a, end) for a in starts]
        self.spans = np.array(spans, dtype=np.int64).reshape(-1, 2)
        self.slope = np.zeros((len(spans), t.size))
        for w, (i, j) in enumerate(self.spans):
            xw = x[i:j + 1] - x[i:j + 1].mean()
            self.slope[w, i:j + 1] = xw / np.dot(xw, xw)
        rng = np.random.default_rng(opts.seed + 1)
        idx = rng.integers(0, y.shape[0], size=(opts.error_resamples, y.shape[0]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            self.err = np.nanstd(self._apply(self.slope, _resampled_means(y, idx)),
                                 axis=0, ddof=1)

    @staticmethod
    def _apply(matrix, means):
        with np.errstate(divide="ignore", invalid="ignore"):
            ly = np.log(means)
        bad = ~np.isfinite(ly)
        out = np.where(bad, 0.0, ly) @ matrix.T
        return np.where((bad.astype(float) @ (matrix != 0).T) > 0, np.nan, out)

    def _lepski(self, slope, err):
        """Per row: the index (into this end's windows) of the longest accepted, or -1."""
        rows = slope.shape[0]
        half = self.opts.slope_z * np.maximum(err, 1e-9)  # curves of one shape: rounding
        with np.errstate(invalid="ignore"):
            top = np.maximum.accumulate(np.nan_to_num(slope - half, nan=np.inf), axis=1)
            bottom = np.minimum.accumulate(np.nan_to_num(slope + half, nan=-np.inf), axis=1)
            inside = (slope >= np.concatenate([np.full((rows, 1), -np.inf), top[:, :-1]], 1)) \
                & (slope <= np.concatenate([np.full((rows, 1), np.inf), bottom[:, :-1]], 1))
        return np.cumprod(inside, axis=1).astype(bool).sum(axis=1) - 1

    def choose(self, means):
        """Per row of ``means`` (rows, times): (window index or -1, flat, slope)."""
        rows = means.shape[0]
        pick = np.full(rows, -1)
        flat = np.zeros(rows, bool)
        if not self.spans.size:
            return pick, flat, np.full(rows, np.nan)
        slope = self._apply(self.slope, means)
        for first, count in self.groups:  # latest end first
            cols = slice(first, first + count)
            k = self._lepski(slope[:, cols], self.err[cols])
            take = ~flat & (k > 0)
            pick = np.where(take, first + k, pick)
            flat |= take
            late = (pick < 0) & (k == 0)  # no flat end yet: the latest usable shortest
            pick = np.where(late, first, pick)
            if flat.all():
                break
        found = pick >= 0
        safe = np.maximum(pick, 0)
        return pick, flat & found, np.where(found, slope[np.arange(rows), safe], np.nan)


def _resampled_means(y, idx):
    """Ensemble means (rows, times) of the member resamples ``idx`` (rows, k), NaN where
    no resampled member has a value: counts times values, as one product."""
    idx = np.asarray(idx, dtype=np.int64).reshape(-1, np.shape(idx)[-1])
    counts = np.zeros((idx.shape[0], y.shape[0]))
    np.add.at(counts, (np.arange(idx.shape[0])[:, None], idx), 1.0)
    have = np.isfinite(y)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (counts @ np.where(have, y, 0.0)) / (counts @ have)


def find_window(t, ybar, layers, opts):
    """``(first, last, flat)`` indices of the window of one member's curve (inclusive);
    (-1, -1, False) if none. Ensembles use :class:`Windows`.

    A given ``opts.window`` is taken as given (``flat`` is then True: not tested).
    Otherwise: among the admissible times (:func:`admissible`), the longest run of
    at least ``min_points`` whose local slopes lie in one band of half-width
    ``slope_tolerance * |median slope|`` (the latest if tied). If no run is that
    flat, the longest admissible run is used and ``flat`` is False: the number is
    then an effective slope, not a scaling exponent.
    """
    ok = admissible(t, ybar, layers, opts)
    if opts.window is not None:
        sel = np.nonzero(ok & (t >= opts.window[0]) & (t <= opts.window[1]))[0]
        if sel.size < 3:
            return -1, -1, False
        return int(sel[0]), int(sel[-1]), True
    slopes = local_slopes(t, ybar)
    good = ok & np.isfinite(slopes)
    med = float(np.median(slopes[good])) if good.any() else 0.0
    half = opts.slope_tolerance * max(abs(med), 1e-3)
    i, j = _longest_band(ok, slopes - half, slopes + half, opts.min_points)
    if i >= 0:
        return int(i), int(j), True
    inf = np.full(t.size, np.inf)
    i, j = _longest_band(ok, -inf, inf, 3)
    return (int(i), int(j), False) if i >= 0 else (-1, -1, False)


def _slope(lt, ly):
    ok = np.isfinite(ly)
    if ok.sum() < 2:
        return np.nan
    return np.polyfit(lt[ok], ly[ok], 1)[0]


def bootstrap_interval(statistic, samples, opts, allow_inf=False, vectorized=False):
    """Bootstrap interval of ``statistic(*samples)`` (each sample resampled on its own):
    BCa, or percentile where BCa fails; with ``allow_inf`` an end may be +-inf (e.g. a
    median beyond ``t_end``). Returns ``(low, high, method)``."""
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = stats.bootstrap(samples, statistic, vectorized=vectorized, batch=100,
                                  confidence_level=opts.confidence, n_resamples=opts.resamples,
                                  method=method, rng=np.random.default_rng(opts.seed))
        lo, hi = res.confidence_interval
        if (np.isfinite(lo) and np.isfinite(hi)) or (
                allow_inf and method == "percentile" and not (np.isnan(lo) or np.isnan(hi))):
            return float(lo), float(hi), method.lower()
    return np.nan, np.nan, "none"


def _bootstrap(statistic, n, opts, allow_inf=False):
    """:func:`_interval` of ``statistic(indices)`` over ``n`` members resampled."""
    return bootstrap_interval(lambda i: statistic(i.astype(int)), (np.arange(n),), opts, allow_inf)


def no_growth():
    """The growth fit of a grid point without one (:func:`fit_growth`)."""
    return {"beta": np.nan, "beta_ci_low": np.nan, "beta_ci_high": np.nan,
            "beta_residual_std": np.nan, "window_start": np.nan, "window_end": np.nan,
            "window_points": 0, "window_flat": 0, "members_used": 0, "ci_method": "none",
            "slope_at_window_start": np.nan, "slope_at_window_end": np.nan,
            "slope_near_cap": np.nan,
            "window_end_fraction": np.nan}


def fit_growth(t, y, layers, opts):
    """Exponent fit of one grid point; ``y`` is (members, time) in layers.

    With two or more members the window is found by :class:`Windows` and the
    interval is a bootstrap over members in which the window is chosen anew on
    every resample, so that it carries the uncertainty of the window's choice:
    BCa, or percentile where BCa fails. With one member, or members that are all
    the same (a deterministic profile), there is no ensemble to resample: the
    interval is the range of the local slopes over the window (``ci_method =
    "slope_range"``), a measure of how far the lattice makes the slope wander, not a
    confidence interval.
    """
    out = no_growth()
    ybar = ensemble_mean(y)
    has = np.any(np.isfinite(y), axis=1)
    rows = y[has]
    # identical members (a deterministic profile run several times) are one member: a
    # bootstrap over copies would give an interval of zero width
    same = rows.shape[0] < 2 or bool(np.all((rows == rows[0]) | (np.isnan(rows)
                                                                 & np.isnan(rows[0]))))
    varied = not same and np.ptp(rows[np.isfinite(rows)]) > 0
    rule = None
    if varied and opts.window is None:
        rule = Windows(t, y[has], layers, opts)
        w, flat, _ = rule.choose(ybar[None, :])
        i, j = rule.spans[w[0]] if w[0] >= 0 else (-1, -1)
        flat = bool(flat[0])
    else:
        i, j, flat = find_window(t, ybar, layers, opts)
    if i < 0:
        return out, (i, j)
    win = slice(i, j + 1)
    lt = np.log(t[win])
    used = np.any(np.isfinite(y[:, win]), axis=1)
    ly = np.log(ybar[win])  # admissible times: every value finite
    line = np.polyfit(lt, ly, 1)
    beta, resid = line[0], ly - np.polyval(line, lt)
    slopes = local_slopes(t, ybar)
    if rule is not None:
        yu = y[has]

        def refit(k, axis=-1):  # vectorized: every resample's window chosen anew
            return rule.choose(_resampled_means(yu, k))[2].reshape(np.shape(k)[:-1])

        lo, hi, method = bootstrap_interval(refit, (np.arange(yu.shape[0]),), opts, vectorized=True)
    elif varied:
        yw = y[used][:, win]
        lo, hi, method = _bootstrap(lambda k: _slope(lt, np.log(ensemble_mean(yw[k]))),
                                    yw.shape[0], opts)
    else:
        s = slopes[win]
        s = s[np.isfinite(s)]
        lo, hi, method = (float(s.min()), float(s.max()), "slope_range") if s.size else (
            np.nan, np.nan, "none")
    out.update(beta=beta, beta_ci_low=lo, beta_ci_high=hi,
               beta_residual_std=float(np.std(resid, ddof=min(2, resid.size - 1))),
               window_start=t[i], window_end=t[j], window_points=j - i + 1,
               window_flat=int(flat), members_used=int(used.sum()), ci_method=method,
               window_end_fraction=float(ybar[j] / layers),
               **end_slopes(t, ybar, (i, j), admissible(t, ybar, layers, opts)))
    return out, (i, j)


def end_slopes(t, ybar, window, ok):
    """How the mean ``ybar`` bends over its window ``(i, j)``: the log-log slopes over
    the window's first and last halves (each at least 3 output times, all inside it),
    and over the last 3 admissible times (``ok``) from ``j`` on: near the saturation
    cap, where saturation makes the slopes turn down."""
    i, j = window
    with np.errstate(divide="ignore", invalid="ignore"):  # t = 0, ybar = 0: -inf, unused
        lt, ly = np.log(t), np.log(ybar)
    mid = i + (j - i) // 2
    head = slice(i, max(i + 2, mid) + 1)
    tail = slice(min(j - 2, mid), j + 1)
    last = j
    while last + 1 < t.size and ok[last + 1]:
        last += 1
    cap = slice(max(i, last - 2), last + 1)
    return {"slope_at_window_start": float(_slope(lt[head], ly[head])),
            "slope_at_window_end": float(_slope(lt[tail], ly[tail])),
            "slope_near_cap": float(_slope(lt[cap], ly[cap]))}


def fit_prefactor(t, y, width, window, opts):
    """``w^3/t`` (m^3/s) over the window with the exponent fixed at 1/3, and its interval
    (a bootstrap over members; with one member the range over the window)."""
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
    else:  # one member: the range of w^3/t over the window (not a confidence interval)
        vals = 3.0 * np.log(ensemble_mean(yw) * width) - np.log(tw)
        vals = vals[np.isfinite(vals)]
        lo, hi = (vals.min(), vals.max()) if vals.size else (np.nan, np.nan)
    return est, float(np.exp(lo)), float(np.exp(hi))


def censored(T):
    """Convergence times with the members that did not converge by ``t_end`` at +inf."""
    return np.where(np.isfinite(T), T, np.inf)


def censored_median(T):
    """Median over all members, non-converged ones counting as later than any converged
    one; NaN if half or more did not converge (the median is then beyond ``t_end``)."""
    med = np.median(censored(T))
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
    full = censored(T)
    if np.isfinite(out["convergence_time_median"]) and T.size >= 2 and np.ptp(conv) > 0:
        lo, hi, _ = _bootstrap(lambda k: np.median(full[k]), T.size, opts, allow_inf=True)
        out.update(convergence_time_ci_low=lo, convergence_time_ci_high=hi)
    return out
