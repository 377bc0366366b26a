"""Fits of sweep datasets: plug-growth exponents and convergence times, with intervals.

For every grid point of a ``dvf sweep`` dataset:

* **Growth exponent** ``beta`` of a length ``y`` (in layers) against time: the
  ensemble mean ``ybar(t)`` (members without that length at a time, e.g. no
  extremal plug, are left out at that time) is fitted as
  ``log ybar = log a + beta log t`` by least squares over a window of output
  times. The window is either given or found (:class:`Windows` for ensembles,
  Lepski's rule anchored at a late end; :func:`find_window` for one member). The
  interval is a bootstrap over members (BCa, :func:`scipy.stats.bootstrap`) with
  the window chosen anew on every resample; with a single member it is the range
  of the local slopes over the window (``ci_method = "slope_range"``), not a
  confidence interval. Beside a prediction: ``beta_consistent``,
  ``beta_distance`` and ``beta_verdict`` (:func:`beta_verdict`); over swept
  layer counts ``beta_inf`` (:func:`finite_size`).
* **Convergence time** ``T`` (first time the stack is one cluster): the median
  over all members, those not converged by ``t_end`` counting as later than
  any that did (so it is unbiased while fewer than half are censored, NaN
  otherwise), with a bootstrap interval; mean and standard deviation of the
  converged members; the fraction that did not converge. Where ``layers`` is
  swept, the exponent of ``median T`` against ``N`` over the ``N`` with a
  median, with a bootstrap interval (members resampled independently at each
  ``N``).
* **Theory beside measurement** (the exact results of ``docs/model.md``): ``beta_predicted`` for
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
import textwrap
import warnings
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .. import profiles, store
from .._version import __version__
from ..errors import InputError
from ..solvers._jit import jit
from . import theory
from .sweep import grid_of

#: lengths that can be fitted: name -> long name (all in layers)
LENGTHS = {
    "extremal_plug_width": "mean width of extremal plugs",
    "max_plug_width": "width of the widest plug",
    "extremal_plug_spacing": "mean spacing of extremal plugs, N / extremal_plug_count",
}

#: the relaxation to E10 is measured where the deviation is small enough to be linear
#: (below RELAX_CAP of the surface velocity) and well above the solve tolerance (above
#: RELAX_FLOOR), on at least RELAX_POINTS output times; it matches E11 within RELAX_TOL
RELAX_CAP, RELAX_FLOOR, RELAX_POINTS, RELAX_TOL = 1e-2, 1e-7, 4, 0.01

#: variables of the fits dataset: name -> (long_name, units, comment); E-numbers are
#: the exact results of docs/model.md
FIT_VARS = {
    "beta": ("growth exponent beta", "1",
             "growth exponent of the fitted length against time (log-log slope)"),
    "beta_ci_low": ("beta interval, lower end", "1", "lower end of the interval of beta"),
    "beta_ci_high": ("beta interval, upper end", "1", "upper end of the interval of beta"),
    "beta_residual_std": ("log-log fit residual std", "1",
                          "standard deviation of the residuals of the log-log fit"),
    "beta_predicted": ("predicted beta", "1", "the exponent theory predicts (E4, E9)"),
    "window_start": ("fit window start", "s", "first output time of the fit window"),
    "window_end": ("fit window end", "s", "last output time of the fit window"),
    "window_points": ("output times in the fit window", "1", "0 where no window was found"),
    "window_flat": ("fit window flat", None, "whether the local slopes are flat within "
                    "tolerance over the window"),
    "members_used": ("members in the fit", "1", "members with the fitted length in the window"),
    "window_end_fraction": ("length over N at window end", "1",
                            "the fitted length at the window's end, over the layer count"),
    "slope_at_window_start": ("local slope at window start", "1",
                              "log-log slope of the mean length over the first half of "
                              "the window (at least 3 output times, all inside it)"),
    "slope_at_window_end": ("local slope at window end", "1",
                            "log-log slope of the mean length over the last half of the "
                            "window (at least 3 output times, all inside it)"),
    "slope_near_cap": ("local slope near the saturation cap", "1",
                       "log-log slope of the mean length over the last 3 admissible output "
                       "times (length <= saturation N) from the window's end on"),
    "beta_consistent": ("beta consistent with prediction", None,
                        "whether the interval of beta contains beta_predicted"),
    "beta_distance": ("beta distance from prediction", "1",
                      "(beta - beta_predicted) over the half-width of beta's interval"),
    "prefactor": ("plug growth prefactor w^3/t", "m3 s-1",
                  "measured w^3/t of the plug at a quadratic maximum, exponent held at 1/3"),
    "prefactor_ci_low": ("prefactor interval, lower end", "m3 s-1",
                         "lower end of the interval of the prefactor"),
    "prefactor_ci_high": ("prefactor interval, upper end", "m3 s-1",
                          "upper end of the interval of the prefactor"),
    "prefactor_predicted": ("predicted prefactor", "m3 s-1", "E4: 12 lambda / C"),
    "prefactor_paper": ("prefactor of the paper's eq. (15)", "m3 s-1",
                        "the paper's eq. (15), 2 lambda / (3 C); E4 corrects it"),
    "convergence_time_median": ("median convergence time", "s",
                                "median time to a single cluster; members not converged by "
                                "t_end count as later (NaN if half or more are)"),
    "convergence_time_ci_low": ("median T interval, lower end", "s",
                                "lower end of the interval of the median convergence time"),
    "convergence_time_ci_high": ("median T interval, upper end", "s",
                                 "upper end of the interval of the median convergence time"),
    "convergence_time_mean": ("mean convergence time", "s",
                              "mean time to a single cluster of the converged members"),
    "convergence_time_std": ("convergence time std", "s", "standard deviation of the "
                             "convergence time of the converged members"),
    "nonconverged_fraction": ("fraction not converged", "1",
                              "fraction of members not one cluster by t_end"),
    "onset_layers": ("layers moving first", "1", "layers of the top cluster at the first "
                     "output time after 0 (incline from rest; needs velocity in the sweep)"),
    "onset_layers_predicted": ("predicted layers moving first", "1",
                               "E8: floor(k*) + 1 with the shallowest rule, N with the ratio "
                               "rule (a rigid plug), 0 if the stack holds"),
    "onset_layers_paper": ("layers moving first, paper", "1",
                           "the paper's eq. (9), n >= k*: ceil(k*)"),
    "onset_rest_holds": ("stack below first plug holds", None, "whether the stack below the "
                         "first plug holds (E8); if not it breaks too and the top cluster "
                         "grows"),
    "critical_depth": ("critical depth k*", "1", "k* = mu_s P / (rho g d (cos a - mu_s "
                       "sin a)), in layers (inf: every depth holds)"),
    "convergence_time_predicted": ("predicted median convergence time", "s",
                                   "median of the members' exact times, eq. (8) of E2"),
    "convergence_time_max_rel_error": ("largest relative T error", "1",
                                       "largest |T - T_E2| / T_E2 over the members"),
    "convergence_time_consistent": ("T equals its E2 time", None,
                                    "whether every member's T equals its E2 time to 1e-8"),
    "surface_velocity": ("surface velocity at t_end", "m s-1", "mu(I) incline: the "
                         "velocity of layer 1 (the free surface) at t_end, member mean"),
    "surface_velocity_predicted": ("steady surface velocity, E10", "m s-1",
                                   "layer 1 of the steady profile (E10, with its stuck cap "
                                   "under a lid; steady regime)"),
    "profile_error": ("steady profile error", "1", "largest |v - v_E10| at t_end over "
                      "layers and members, over the predicted surface velocity"),
    "arrest_time": ("arrest time", "s", "median over members of the first output time "
                    "from which every layer stays at rest (to the output times); NaN "
                    "unless every member stops. Not the convergence time: under a lid the "
                    "stack can become one plug sliding on plate B first"),
    "profile_exponent": ("profile exponent against depth", "1", "log-log slope of "
                         "v_1 - v_i against the depth i - 1 at t_end (Bagnold: 3/2)"),
    "profile_exponent_predicted": ("profile exponent of E10", "1", "the same fit on the "
                                   "exact discrete profile (3/2 in the continuum limit)"),
    "relaxation_time": ("relaxation time to E10", "s", "median over members of the "
                        "e-folding time of the largest deviation from E10, fitted on the "
                        f"output times where it is between {RELAX_FLOOR:g} and {RELAX_CAP:g} "
                        "of the predicted surface velocity (NaN with fewer than "
                        f"{RELAX_POINTS} of them)"),
    "relaxation_time_min": ("shortest member relaxation time", "s", "the members' range, "
                            "not a confidence interval: the time is a property of the "
                            "scene, and the members differ only by what is left of their "
                            "faster modes"),
    "relaxation_time_max": ("longest member relaxation time", "s", "see relaxation_time_min"),
    "relaxation_time_predicted": ("relaxation time of E11", "s", "1 over the smallest "
                                  "eigenvalue of the flow linearised about E10 (dt -> 0)"),
    "relaxation_time_predicted_dt": ("E11 relaxation time at the run's dt", "s",
                                     "dt / ln(1 + dt / relaxation_time_predicted): E11 under "
                                     "implicit Euler steps of the run's dt"),
    "relaxation_time_continuum": ("continuum relaxation time, E11", "s", "N^(3/2) / (mu' "
                                  "sqrt(g cos theta / d) (3 j / 4)^2), j the first zero of "
                                  "J_(-1/3): the limit of many layers"),
    "relaxation_time_consistent": ("relaxation time matches E11", None, "whether every "
                                   "member's relaxation time is within a relative "
                                   f"{RELAX_TOL:g} of relaxation_time_predicted_dt"),
    "max_inertial_number": ("largest inertial number reached", "1", "mu(I): the largest I "
                            "of any interface at any step, over the members; beyond "
                            "store.MUI_RANGE the law is extrapolated (see "
                            "inertial_number_note)"),
}

#: reasons given beside a measurement that disagrees with its prediction or is NaN
VERDICT_VARS = {"beta_verdict": ("why beta differs from prediction", None,
                                 "'' where beta and beta_predicted agree"),
                "beta_reason": ("why beta is NaN", None, "'' where beta was fitted"),
                "convergence_time_reason": ("why the median convergence time is NaN", None,
                                            "'' where it is known"),
                "inertial_number_note": ("where mu(I) is extrapolated", None,
                                         "'' where max_inertial_number is within the "
                                         "range mu(I) was fitted on")}

#: mu(I) on an incline: the regime, measured and predicted
REGIME_VARS = {
    "flow_regime": ("flow regime at t_end", None, "mu(I) incline: arrest (every member at "
                    "rest), steady (mean velocity changing by less than 1e-6 of itself over "
                    "the last output interval), accelerating (gaining speed, and faster than "
                    "any steady state), or transient (not yet settled); '' elsewhere"),
    "flow_regime_predicted": ("predicted flow regime", None, "from the stress ratios r_j "
                              "= q_j / P_j of a steady state (with a lid, r_j < tan theta): "
                              "arrest (r_j <= mu_s everywhere), steady (r_j < mu_2 "
                              "everywhere) or accelerating (r_j >= mu_2 somewhere)"),
}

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

#: counts (stored as integers) and yes/no flags (0/1 integers with flag_values)
COUNT_VARS = ("window_points", "members_used", "onset_layers", "onset_layers_predicted",
              "onset_layers_paper")
FLAG_VARS = ("window_flat", "beta_consistent", "onset_rest_holds",
             "convergence_time_consistent", "beta_inf_consistent", "relaxation_time_consistent")

#: why a variable can be left out of a fits file (all NaN there): its name's prefix ->
#: the reason, written into the ``omitted_variables`` attribute
OMITTED_BECAUSE = {
    "prefactor": "no grid point is a parabola with a quadratic maximum (E4)",
    "onset": "no grid point is an incline from rest (E8)",
    "onset_layers": "no grid point is an incline from rest with velocities kept (E8)",
    "onset_layers_predicted": "no grid point is an incline from rest (E8)",
    "onset_layers_paper": "no grid point is an incline from rest (E8)",
    "critical_depth": "no grid point is an incline from rest (E8)",
    "convergence_time_predicted": "no grid point is a graded channel (E2)",
    "convergence_time_max_rel_error": "no grid point is a graded channel (E2)",
    "convergence_time_consistent": "no grid point is a graded channel (E2)",
    "convergence_time": "too few members converged by t_end at every grid point (see "
                        "nonconverged_fraction)",
    "members_used": "no grid point has a fit window (see window_points)",
    "beta_predicted": "theory predicts beta at no grid point (E4, E9)",
    "beta_consistent": "theory predicts beta at no grid point (E4, E9)",
    "beta_distance": "theory predicts beta at no grid point (E4, E9)",
    "beta_inf_predicted": "theory predicts beta at no grid point (E4, E9)",
    "beta_inf_consistent": "theory predicts beta at no grid point (E4, E9)",
    "beta_inf": "see beta_inf_reason",
    "convergence_exponent_predicted": "no grid point is a graded channel (E2)",
    "convergence_exponent": "see convergence_exponent_reason",
    "beta": "no grid point has a fit window (see window_points)",
    "surface_velocity": "no grid point is a mu(I) incline with velocities kept (E10)",
    "profile": "no grid point is a mu(I) incline in its steady regime with velocities "
               "kept (E10)",
    "relaxation_time": "no grid point is a mu(I) incline in its steady regime with "
                       "velocities kept (E11)",
    "relaxation_time_min": "no grid point came close enough to E10 by t_end to measure "
                           f"its relaxation (within {RELAX_CAP:g} of E10)",
    "relaxation_time_max": "no grid point came close enough to E10 by t_end to measure "
                           f"its relaxation (within {RELAX_CAP:g} of E10)",
    "relaxation_time_consistent": "no grid point came close enough to E10 by t_end to "
                                  f"measure its relaxation (within {RELAX_CAP:g} of E10)",
    "window": "no grid point has a fit window (see window_points)",
    "slope_at_window_end": "no grid point has a fit window (see window_points)",
    "slope_at_window_start": "no grid point has a fit window (see window_points)",
    "slope_near_cap": "no grid point has a fit window (see window_points)",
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


def _interval(statistic, samples, opts, allow_inf=False, vectorized=False):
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
    return _interval(lambda i: statistic(i.astype(int)), (np.arange(n),), opts, allow_inf)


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

        lo, hi, method = _interval(refit, (np.arange(yu.shape[0]),), opts, vectorized=True)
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


def beta_verdict(row, members_needed=10):
    """``(consistent, distance, reason)`` of a fitted beta against its prediction: the
    reason says why they differ, '' where they agree (NaN, NaN, '' without one).

    The diagnosis reads how the mean length bends over the window
    (:func:`end_slopes`): local slopes that move toward the prediction from the
    window's first half to its last are a finite-size crossover (larger N, or
    ``beta_inf``); slopes that fall over the window and stay low near the saturation
    cap are saturation pulling beta down (a lower ``saturation`` cap); otherwise beta
    just differs."""
    pred, beta = row["beta_predicted"], row["beta"]
    lo, hi = row["beta_ci_low"], row["beta_ci_high"]
    if not (np.isfinite(pred) and np.isfinite(beta) and np.isfinite(lo) and np.isfinite(hi)):
        return np.nan, np.nan, ""
    half = max(0.5 * (hi - lo), 1e-15)
    distance = (beta - pred) / half
    if lo <= pred <= hi:
        return 1.0, distance, ""
    start, end = row.get("slope_at_window_start", np.nan), row["slope_at_window_end"]
    cap = row.get("slope_near_cap", np.nan)
    way = np.sign(pred - beta)  # +1: the prediction is above beta
    bend = end - start  # how the local slopes move over the window
    toward = np.isfinite(bend) and np.sign(bend) == way and abs(bend) > half
    falls = (way > 0 and np.isfinite(bend) and np.isfinite(cap)
             and bend < -half and cap < start - half)
    if row["ci_method"] != "slope_range" and row["members_used"] < members_needed:
        reason = f"too few members ({int(row['members_used'])})"
    elif not row["window_flat"]:
        reason = ("no flat window (the local slopes still change everywhere: a finite-size "
                  "crossover): an effective slope, not a scaling exponent")
    elif toward:
        reason = (f"local slopes still {'rising' if way > 0 else 'falling'} toward the "
                  f"prediction over the window ({start:.3g} over its first half, {end:.3g} "
                  "over its last): a finite-size crossover (larger N, or beta_inf over N)")
    elif falls:
        reason = (f"window reaches saturation: the local slopes fall over it ({start:.3g} "
                  f"over its first half, {end:.3g} over its last) and near the cap "
                  f"({cap:.3g}; the length is {row['window_end_fraction']:.2g} N at the "
                  "window's end); a lower --saturation leaves that out")
    else:
        reason = (f"outside the interval, {abs(distance):.2g} half-widths of it from beta "
                  "(no bend of the slopes explains it)")
    return 0.0, distance, reason


def _no_window_reason(row, opts):
    """Why a grid point with plug growth has no beta ('' where it has one)."""
    if np.isfinite(row["beta"]):
        return ""
    if opts.window is not None:
        return "the given window holds fewer than 3 output times with a usable length"
    return (f"no fit window: the mean length is between {opts.lattice:g} layers and "
            f"{opts.saturation:g} N at too few consecutive output times (min_points "
            f"{opts.min_points}); longer runs or more output times may give one")


def _depth_exponent(v):
    """Log-log slope of ``v_1 - v_i`` against the depth ``i - 1`` (layers 2..N)."""
    depth = np.arange(1, v.size, dtype=float)
    drop = v[0] - v[1:]
    ok = drop > 0
    if ok.sum() < 3:
        return np.nan
    return float(np.polyfit(np.log(depth[ok]), np.log(drop[ok]), 1)[0])




def relaxation_times(t, v, expect):
    """Per member, the e-folding time (s) of the largest deviation of ``v`` (members, time,
    layer) from the steady profile ``expect``: the least-squares slope of its log against
    time from the first output time it is below :data:`RELAX_CAP` of the surface
    velocity until it first falls below :data:`RELAX_FLOOR`. NaN where fewer than
    :data:`RELAX_POINTS` output times qualify or it does not decay."""
    dev = np.abs(v - expect).max(axis=2) / expect[0]
    out = np.full(dev.shape[0], np.nan)
    for k, e in enumerate(dev):
        above = np.nonzero(e >= RELAX_CAP)[0]
        start = above[-1] + 1 if above.size else 0
        low = np.nonzero(e[start:] <= RELAX_FLOOR)[0]
        stop = start + low[0] if low.size else e.size
        if stop - start >= RELAX_POINTS:
            slope = np.polyfit(t[start:stop], np.log(e[start:stop]), 1)[0]
            if slope < 0:
                out[k] = -1.0 / slope
    return out


def steady_flow(t, v, scene):
    """mu(I) on an incline (E10 and its generalisation to a lid, :func:`theory.incline_flow`):
    the regime reached beside the predicted one, the arrest time where the flow stops,
    and in the steady regime the profile against the steady profile. ``v``: velocities
    (members, time, layer)."""
    flow = theory.incline_flow(scene)
    mean = v.mean(axis=(0, 2))
    out = {"flow_regime_predicted": flow.regime,
           "surface_velocity": float(v[:, -1, 0].mean()),
           "arrest_time": arrest_time(t, v)}
    if np.all(v[:, -1] == 0.0):
        regime = "arrest"
    elif t.size >= 2 and abs(mean[-1] - mean[-2]) <= 1e-6 * abs(mean[-1]):
        regime = "steady"
    else:
        regime = "transient"
    expect = flow.velocity if flow.regime == "steady" else None
    # still gaining speed: accelerating only once past the steady state theory allows (a
    # flow near the boundary of acceleration approaches its steady state slowly, from below)
    rising = t.size >= 3 and mean[-1] - mean[-2] > 0 and mean[-2] - mean[-3] > 0
    if regime == "transient" and rising and (expect is None
                                             or out["surface_velocity"] > expect[0]):
        regime = "accelerating"
    out["flow_regime"] = regime
    if expect is not None:
        out["surface_velocity_predicted"] = float(expect[0])
        out["profile_error"] = float(np.abs(v[:, -1] - expect).max() / expect[0])
        out["profile_exponent"] = _depth_exponent(v[:, -1].mean(axis=0))
        out["profile_exponent_predicted"] = _depth_exponent(expect)
        if theory.relaxation_rate(scene) is not None:
            out.update(_relaxation(t, v, expect, scene))
    return out


def arrest_time(t, v):
    """The median over members of the first output time from which every layer stays at
    rest (``v``: members, time, layer); NaN unless every member comes to rest. With a
    lid a stack can become one plug sliding on plate B before it stops, so this is not
    the convergence time (docs/model.md, E10); it is known to the output times only."""
    still = np.all(v == 0.0, axis=2)  # (members, time)
    stays = np.flip(np.logical_and.accumulate(np.flip(still, axis=1), axis=1), axis=1)
    if not stays[:, -1].all():
        return np.nan
    return float(np.median(t[np.argmax(stays, axis=1)]))


def _relaxation(t, v, expect, scene):
    """The measured relaxation to E10 beside E11 (:func:`relaxation_times`)."""
    from ..solvers import stepping

    rate = theory.relaxation_rate(scene)
    dt = float(stepping.OPTIONS.merge(scene, {})["dt"])
    expected = float(theory.relaxation_time_implicit(rate, dt))
    out = {"relaxation_time_predicted": 1.0 / rate, "relaxation_time_predicted_dt": expected,
           "relaxation_time_continuum": theory.relaxation_continuum(scene) or np.nan}
    tau = relaxation_times(t, v, expect)
    if np.isfinite(tau).any():
        out.update(relaxation_time=float(np.nanmedian(tau)),
                   relaxation_time_min=float(np.nanmin(tau)),
                   relaxation_time_max=float(np.nanmax(tau)),
                   relaxation_time_consistent=float(np.isfinite(tau).all() and np.all(
                       np.abs(tau / expected - 1.0) <= RELAX_TOL)))
    return out


def fit_dataset(ds, opts=None, progress=None, history=None):
    """Fit every grid point of a sweep dataset; returns the fits as an ``xarray.Dataset``.

    ``progress(done, total)`` is called after each grid point. ``history``: the
    step to append to the sweep's history (default: this call and its options).
    Variables that are NaN at every grid point are left out and named, with the
    reason, in the ``omitted_variables`` attribute; :func:`with_omitted` puts them
    back as NaN.
    """
    opts = opts or FitOptions()
    opts.check()
    sw = grid_of(ds)
    t = ds["t"].values
    shape = sw.shape
    cols = {name: np.full(shape, np.nan) for name in FIT_VARS}
    method = np.full(shape, "none", dtype=object)
    texts = {name: np.full(shape, "", dtype=object) for name in VERDICT_VARS}
    regimes = {name: np.full(shape, "", dtype=object) for name in REGIME_VARS}
    points = sw.points()
    for p, point in enumerate(points):
        at = np.unravel_index(p, shape) if shape else ()
        sel = dict(zip(sw.dims, point))
        sub = ds.sel(sel) if sel else ds
        scene = sw.scene(p)
        skip = theory.growth_reason(scene)
        y = None if skip else lengths(sub, opts.observable, scene.layers)
        growth, window = (no_growth(), (-1, -1)) if skip else fit_growth(
            t, y, scene.layers, opts)
        row = dict(growth)
        method[at] = row.pop("ci_method")
        row.update(theory.predictions(scene, opts.observable))
        row["ci_method"] = method[at]
        row["beta_consistent"], row["beta_distance"], texts["beta_verdict"][at] = \
            beta_verdict(row)
        del row["ci_method"]
        texts["beta_reason"][at] = skip or _no_window_reason(row, opts)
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
            row["convergence_time_consistent"] = float(
                row["convergence_time_max_rel_error"] <= 1e-8)
        onset = theory.incline_onset(scene)
        if onset is not None:
            row.update(critical_depth=onset[0], onset_layers_predicted=onset[1],
                       onset_layers_paper=onset[2], onset_rest_holds=onset[3])
            first = np.nonzero(t > 0)[0]
            if "velocity" in sub and first.size:
                v = sub["velocity"].isel(member=0, t=first[0]).values[: scene.layers]
                row["onset_layers"] = theory.top_cluster(v)
        regime = theory.incline_regime(scene)
        if "velocity" in sub and regime is not None:
            flow = steady_flow(t, sub["velocity"].values[..., : scene.layers], scene)
            regimes["flow_regime"][at] = flow.pop("flow_regime")
            regimes["flow_regime_predicted"][at] = flow.pop("flow_regime_predicted")
            row.update(flow)
        texts["convergence_time_reason"][at] = theory.convergence_reason(scene, T, regime)
        if "max_inertial_number" in sub:
            row["max_inertial_number"] = float(np.nanmax(sub["max_inertial_number"].values))
            texts["inertial_number_note"][at] = store.inertial_number_warning(
                row["max_inertial_number"], number=False)
        for name, value in row.items():
            cols[name][at] = value
        if progress is not None:
            progress(p + 1, len(points))
    dims = tuple(sw.dims)
    coords = {dim: ds[dim] for dim in sw.dims}
    data = {name: (dims, cols[name], store.attrs(*FIT_VARS[name])) for name in FIT_VARS}
    data["ci_method"] = (dims, method.astype(str), store.attrs(
        "how the beta interval was made", comment="bca or percentile: bootstrap over "
        "members, the window chosen anew in each resample; slope_range (one member, or "
        "identical members): the "
        "range of the local slopes over the window, not a confidence interval; 'given "
        "window': the bootstrap with the window held; none: no window"))
    for name, col in texts.items():
        if name in ("beta_verdict", "beta_reason") or col.any():
            data[name] = (dims, col.astype(str), store.attrs(*VERDICT_VARS[name]))
    if any(col.any() for col in regimes.values()):
        for name, col in regimes.items():
            data[name] = (dims, col.astype(str), store.attrs(*REGIME_VARS[name]))
    fits = xr.Dataset(data, coords=coords)
    fits.update(convergence_scaling(ds, sw, opts, fits))
    fits.update(finite_size(fits, sw, opts))
    fits = _stored_types(_omit_empty(fits))
    fits.attrs = {
        "title": f"dvf fits of sweep {sw.name}", "Conventions": store.CONVENTIONS,
        "source": store.SOURCE, "dvf_version": __version__,
        "observable": opts.observable, "observable_long_name": LENGTHS[opts.observable],
        "confidence": opts.confidence, "resamples": opts.resamples,
        "options": options_text(opts),
        "window_rule": WINDOW_RULE if opts.window is None else "given (--window)",
        "sweep": sw.text, "sweep_sha256": sw.digest,
        "history": store.append_history(ds.attrs.get("history", ""), store.history_line(
            history or f"dvf.study.fit.fit_dataset(observable={opts.observable!r})")),
        "omitted_variables": fits.attrs["omitted_variables"],  # set by _omit_empty
    }
    return fits


def options_text(opts):
    """The fit options as recorded in a fits file (``options``, JSON)."""
    return json.dumps({k: v for k, v in vars(opts).items()})


def _omit_empty(fits):
    """``fits`` without its numeric variables that are NaN everywhere; the
    ``omitted_variables`` attribute names each with the reason (:data:`OMITTED_BECAUSE`)."""
    gone = [name for name, var in fits.data_vars.items()
            if var.dtype.kind == "f" and not np.isfinite(var.values).any()]
    by_reason = {}
    for name in gone:
        prefix = max((p for p in OMITTED_BECAUSE if name.startswith(p)), key=len, default=None)
        by_reason.setdefault(OMITTED_BECAUSE.get(prefix, "NaN at every grid point"),
                             []).append(name)
    fits = fits.drop_vars(gone)
    fits.attrs["omitted_variables"] = "; ".join(f"{', '.join(names)}: {why}"
                                                for why, names in by_reason.items())
    return fits


def with_omitted(fits):
    """``fits`` with the variables its file left out (``omitted_variables``) back, as NaN,
    so that readers need not ask which are there. A no-op on a complete ``fits``."""
    dims = fits["ci_method"].dims
    fits = fits.copy()
    # the scaling and finite-size variables were made (over the dimensions other than
    # layers) only where their reason variable is there
    for table, made in ((FIT_VARS, True), (SCALING_VARS, "convergence_exponent_reason" in fits),
                        (FINITE_SIZE_VARS, "beta_inf_reason" in fits)):
        at = dims if table is FIT_VARS else tuple(d for d in dims if d != "layers")
        for name, meta in table.items():
            if name in fits or not made:
                continue
            fits[name] = xr.DataArray(np.full([fits.sizes[d] for d in at], np.nan), dims=at,
                                      attrs=store.attrs(*meta))
    return fits


def _stored_types(fits):
    """Counts and flags stored as integers: int32 / int8, in memory where none is
    missing, else on disk with a ``_FillValue`` (xarray reads them back as floats with
    NaN where missing, as for any integer variable with a fill value)."""
    for name in COUNT_VARS + FLAG_VARS:
        if name not in fits:
            continue
        var = fits[name]
        dtype = np.int8 if name in FLAG_VARS else np.int32
        if name in FLAG_VARS:
            var.attrs.update(flag_values=np.array([0, 1], dtype=dtype), flag_meanings="no yes")
        if np.isfinite(var.values).all():
            fits[name] = var.astype(dtype, keep_attrs=True)
        else:
            var.encoding.update(dtype=dtype, _FillValue=dtype(-1 if name in FLAG_VARS
                                                              else np.iinfo(dtype).min))
    return fits


def _other_combos(sw):
    """The grid dimensions other than ``layers``, their shape, and every combination of
    their values with its index."""
    others = [d for d in sw.dims if d != "layers"]
    values = [sw.values[sw.dims.index(d)] for d in others]
    shape = tuple(len(v) for v in values)
    combos = [(tuple(v.index(c) for v, c in zip(values, combo)), dict(zip(others, combo)))
              for combo in itertools.product(*values)]
    return others, shape, combos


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
                samples.append(_censored(T))
                predicted.append(float(expected.sel(layers=n)))
        if len(ns) < 3:
            reason[at] = (f"{len(ns)} of {len(layer_values)} layer counts have a median T "
                          "(less than half censored): 3 are needed")
            continue
        ln = np.log(np.asarray(ns, float))

        def slope(*s, axis=-1):
            med = np.log([np.median(x) for x in s])
            return np.polyfit(ln, med, 1)[0] if np.all(np.isfinite(med)) else np.nan

        lo, hi, _ = _interval(slope, tuple(samples), opts, allow_inf=True)
        cols["convergence_exponent"][at] = slope(*samples)
        cols["convergence_exponent_ci_low"][at] = lo
        cols["convergence_exponent_ci_high"][at] = hi
        if np.all(np.isfinite(predicted)):
            cols["convergence_exponent_predicted"][at] = np.polyfit(ln, np.log(predicted), 1)[0]
    return _layer_arrays(ds, others, cols, {"convergence_exponent_reason": (
        reason, ("why convergence_exponent is NaN", None, "'' where it is not"))},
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


def fmt(x, digits=4):
    if isinstance(x, str):
        return x
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def table_rows(fits):
    """One dict per grid point: the grid values and the main fitted numbers."""
    fits = with_omitted(fits)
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
                     "onset_layers_paper", "onset_rest_holds", "beta_consistent",
                     "beta_distance"):
            row[name] = sub[name].item()
        row["ci_method"] = str(sub["ci_method"].item())
        row["beta_verdict"] = str(sub["beta_verdict"].item())
        row["window_given"] = fits.attrs.get("window_rule", "").startswith("given")
        rows.append(row)
    return rows


def window_mark(r, given=" (given)", not_flat=" (not flat)"):
    """What a table says beside a window: given, not flat, or nothing."""
    return given if r["window_given"] else ("" if r["window_flat"] else not_flat)


def verdict_text(r):
    """The verdict of a row against its prediction, in a few words."""
    if not np.isfinite(r["beta_consistent"]):
        return ""
    if r["beta_consistent"] == 1:
        return "agrees"
    return "differs: " + r["beta_verdict"]


def interval_text(r, lo="beta_ci_low", hi="beta_ci_high"):
    """``[lo, hi]``, marked ``range`` where it is the one-member range of slopes."""
    text = f"[{fmt(r[lo])}, {fmt(r[hi])}]"
    return ("range " + text) if r["ci_method"] == "slope_range" else text


def scaling_lines(fits, g=None):
    """One line per combination of the other grid keys: T ~ N^a and beta_inf."""
    g = g or fmt
    fits = with_omitted(fits)
    out = []
    for name in ("convergence_exponent", "beta_inf"):
        if name not in fits:
            continue
        var = fits[name]
        for point in itertools.product(*[fits[k].values.tolist() for k in var.dims]):
            sel = dict(zip(var.dims, point))
            where = ", ".join(f"{k} = {v}" for k, v in sel.items())
            c = fits.sel(sel) if sel else fits
            at = f" at {where}" if where else ""
            if name == "convergence_exponent":
                line = (f"median T ~ N^a{at}: a = {g(c[name].item())} "
                        f"[{g(c[name + '_ci_low'].item())}, {g(c[name + '_ci_high'].item())}]")
                pred = c["convergence_exponent_predicted"].item()
                if np.isfinite(pred):
                    line += f"; exact E2 expectation over the same N: {g(pred)}"
                why = str(c["convergence_exponent_reason"].item())
            else:
                line = (f"beta_inf{at} (beta(N) = beta_inf + a N^-omega): {g(c[name].item())} "
                        f"[{g(c['beta_inf_ci_low'].item())}, {g(c['beta_inf_ci_high'].item())}]")
                pred = c["beta_inf_predicted"].item()
                if np.isfinite(pred):
                    ok = c["beta_inf_consistent"].item() == 1
                    line += f"; predicted {g(pred)}: {'agrees' if ok else 'differs'}"
                why = str(c["beta_inf_reason"].item())
            out.append(line + (f" ({why})" if why else ""))
    return out


def _columns(head, lines):
    """``head`` and ``lines`` (lists of strings) as aligned plain-text lines."""
    widths = [max(len(h), *(len(line[i]) for line in lines)) if lines else len(h)
              for i, h in enumerate(head)]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths)).rstrip()]
    return out + ["  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip()
                  for line in lines]


def format_flow_table(fits, notes=True):
    """mu(I) inclines: per grid point the regime beside its prediction, the surface
    velocity beside E10, the profile error, the relaxation time beside E11 at the run's
    dt, and where the flow stops its arrest time (:func:`arrest_time`)."""
    fits = with_omitted(fits)
    keys = list(fits["flow_regime"].dims)
    slope = ["theta"] if "tilt" in keys else []  # the slope from horizontal
    head = keys + slope + ["regime", "predicted", "v_s (m/s)", "E10", "error", "tau (s)",
                           "E11 at dt", "arrest (s)", "T (s)", "max I"]
    lines = []
    for r, point in flow_points(fits, keys):
        theta = [fmt(90.0 - point[keys.index("tilt")])] if slope else []
        lines.append([str(v) for v in point] + theta + flow_cells(r))
    legend = [("theta: the slope from horizontal (degrees); " if slope else "")
              + "v_s: the surface velocity, beside E10's; error: the profile's largest "
              "error over v_s; tau: the relaxation time, beside E11's at the run's dt; T: "
              "the median convergence time; max I: the largest inertial number"]
    return "\n".join(_columns(head, lines) + _wrapped(legend + (reason_lines(fits) if notes
                                                                 else [])))


def _wrapped(lines):
    """Note lines wrapped to :data:`TABLE_WIDTH`, continuations indented."""
    return [part for line in lines
            for part in textwrap.wrap(line, TABLE_WIDTH, subsequent_indent="    ")]


def flow_points(fits, keys):
    for point in itertools.product(*[fits[k].values.tolist() for k in keys]):
        yield (fits.sel(dict(zip(keys, point))) if keys else fits), point


def flow_cells(r, g=fmt):
    """The flow table's cells of one grid point ``r`` of (complete) fits, after its keys."""
    big = _text(r, "inertial_number_note")
    return [str(r["flow_regime"].item()) or "-", str(r["flow_regime_predicted"].item()) or "-",
            g(r["surface_velocity"].item()), g(r["surface_velocity_predicted"].item()),
            g(r["profile_error"].item(), 2), g(r["relaxation_time"].item()),
            g(r["relaxation_time_predicted_dt"].item()), g(r["arrest_time"].item()),
            g(r["convergence_time_median"].item()),
            g(r["max_inertial_number"].item(), 3) + (" (!)" if big else "")]


def _text(r, name):
    return str(r[name].item()) if name in r else ""


def reason_lines(fits):
    """Lines under a table: why growth fits and median convergence times are missing, and
    where mu(I) was extrapolated (each reason once, with its count of grid points)."""
    out = []
    for name, lead in (("beta_reason", "no growth fit"),
                       ("convergence_time_reason", "no median T"),
                       ("inertial_number_note", "(!)")):
        if name not in fits:
            continue
        values = np.asarray(fits[name].values).ravel().tolist()
        for why in dict.fromkeys(v for v in values if v):
            out.append(f"{lead} at {values.count(why)} of {len(values)} point(s): {why}")
    return out


#: the width the text tables' notes are wrapped to (the tables themselves fit in it)
TABLE_WIDTH = 120


def format_table(fits):
    """A plain-text table of every grid point's fitted numbers (mu(I) inclines: the
    flow table of :func:`format_flow_table`, and the growth table only where some point
    has a growth fit)."""
    conf = int(round(100 * float(fits.attrs.get("confidence", 0.95))))
    fits = with_omitted(fits)
    flow = "flow_regime" in fits and bool((fits["flow_regime"] != "").any())
    if flow and not np.isfinite(fits["beta"].values).any():
        return format_flow_table(fits)
    keys = list(fits["beta"].dims)
    head = keys + ["beta", f"{conf}% CI", "pred.", "verdict", "window (s)", "memb.",
                   "T (s)", f"{conf}% CI", "cens."]
    lines, notes, marked = [], {}, False
    for r in table_rows(fits):
        verdict = verdict_text(r)
        if verdict.startswith("differs: "):  # the reason as a numbered note below
            number = notes.setdefault(verdict[len("differs: "):], len(notes) + 1)
            verdict = f"differs [{number}]"
        mark = window_mark(r, " g", " *")
        marked = marked or bool(mark)
        lines.append([str(r[k]) for k in keys] + [
            fmt(r["beta"]), interval_text(r), fmt(r["beta_predicted"]), verdict,
            f"{fmt(r['window_start'], 3)}-{fmt(r['window_end'], 3)}{mark}",
            str(int(r["members_used"])), fmt(r["convergence_time_median"]),
            f"[{fmt(r['convergence_time_ci_low'], 3)}, "
            f"{fmt(r['convergence_time_ci_high'], 3)}]",
            fmt(r["nonconverged_fraction"], 3)])
    legend = ["T: the median convergence time; cens.: the fraction of members not one "
              "cluster by t_end"]
    if marked:
        legend.append("window: * no flat window (an effective slope), g given (--window)")
    below = legend + [f"[{n}] {why}" for why, n in notes.items()] + scaling_lines(fits) \
        + reason_lines(fits)
    out = _columns(head, lines) + _wrapped(below)
    if flow:
        out += ["", format_flow_table(fits, notes=False)]
    return "\n".join(out)
