"""Fits of sweep datasets: plug-growth exponents and convergence times, with intervals.

This module makes the fits dataset (:func:`fit_dataset`, its variables in
:data:`FIT_VARS`); the windows and intervals are in :mod:`.windows`, the verdicts
and flow measures in :mod:`.verdicts`, the fits across layer counts in
:mod:`.finite_size` and the text tables in :mod:`dvf.study.report.tables`.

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

import json

import numpy as np
import xarray as xr

from .. import profiles, store
from .._version import __version__
from . import theory
from .dataset import grid_of
from .windows import (LENGTHS, WINDOW_RULE, FitOptions, convergence_stats, fit_growth,
                      fit_prefactor, lengths, no_growth)
from .verdicts import (RELAX_CAP, RELAX_FLOOR, RELAX_POINTS, RELAX_TOL, beta_verdict,
                       no_window_reason, steady_flow)
from .finite_size import FINITE_SIZE_VARS, SCALING_VARS, convergence_scaling, finite_size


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
                                         "range mu(I) was fitted on"),
                "prediction_note": ("what the predictions assume", None, "'' where the "
                                    "grid point is within the assumptions of the "
                                    "predictions beside it (uniform layers and mu_d P; "
                                    "with [packing]: K = 0) and "
                                    "none is withheld (a graded point outside E2's or "
                                    "E12c's assumptions gets no predicted time)")}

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


#: counts (stored as integers) and yes/no flags (0/1 integers with flag_values)
COUNT_VARS = ("window_points", "members_used", "onset_layers", "onset_layers_predicted",
              "onset_layers_paper")
FLAG_VARS = ("window_flat", "beta_consistent", "onset_rest_holds",
             "convergence_time_consistent", "beta_inf_consistent", "relaxation_time_consistent")

#: why a variable can be left out of a fits file (all NaN there): its name's prefix ->
#: the reason, written into the ``omitted_variables`` attribute
GRADED_NONE = ("no grid point is a graded channel or pipe within the assumptions of E2 or "
               "E12c (see prediction_note)")
OMITTED_BECAUSE = {
    "prefactor": "no grid point is a parabola with a quadratic maximum (E4)",
    "onset": "no grid point is an incline from rest (E8)",
    "onset_layers": "no grid point is an incline from rest with velocities kept (E8)",
    "onset_layers_predicted": "no grid point is an incline from rest (E8)",
    "onset_layers_paper": "no grid point is an incline from rest (E8)",
    "critical_depth": "no grid point is an incline from rest (E8)",
    "convergence_time_predicted": GRADED_NONE,
    "convergence_time_max_rel_error": GRADED_NONE,
    "convergence_time_consistent": GRADED_NONE,
    "convergence_time": "too few members converged by t_end at every grid point (see "
                        "nonconverged_fraction)",
    "members_used": "no grid point has a fit window (see window_points)",
    "beta_predicted": "theory predicts beta at no grid point (E4, E9)",
    "beta_consistent": "theory predicts beta at no grid point (E4, E9)",
    "beta_distance": "theory predicts beta at no grid point (E4, E9)",
    "beta_inf_predicted": "theory predicts beta at no grid point (E4, E9)",
    "beta_inf_consistent": "theory predicts beta at no grid point (E4, E9)",
    "beta_inf": "see beta_inf_reason",
    "convergence_exponent_predicted": GRADED_NONE,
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
        texts["beta_reason"][at] = skip or no_window_reason(row, opts)
        if np.isfinite(row["beta_predicted"]):
            texts["prediction_note"][at] = theory.prediction_note(scene)
        if np.isfinite(row["prefactor_predicted"]) and window[0] >= 0:
            k, lo, hi = fit_prefactor(t, y, scene.width, window, opts)
            row.update(prefactor=k, prefactor_ci_low=lo, prefactor_ci_high=hi)
        T = sub["convergence_time"].values
        row.update(convergence_stats(T, opts))
        members = sub["member"].values
        point = sw.point_index(p)
        pred, why = theory.e2_prediction(
            scene, [profiles.member_seeds(sw.seed, 1, int(k), point)[0] for k in members])
        if why:  # a graded point outside E2's (or E12c's) assumptions: said, not predicted
            texts["prediction_note"][at] = "; ".join(
                filter(None, [texts["prediction_note"][at], why]))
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
    coords.update({name: ds[name] for name in ds.coords  # a [zip]'s partners, on its axis
                   if name not in coords and ds[name].dims and set(ds[name].dims) <= set(dims)})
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


