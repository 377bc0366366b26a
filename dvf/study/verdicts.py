"""Measurements set beside theory: the growth-exponent verdict and the mu(I) flow measures.

:func:`beta_verdict` says in words why a fitted beta differs from its prediction
(or that it does not); :func:`no_window_reason` why no window was found. For
rate-dependent friction, :func:`steady_flow` measures a steady incline flow
against E10, :func:`relaxation_times` the approach to it against E11 and
:func:`arrest_time` an arrest (``docs/model.md``).
"""

import numpy as np

from . import theory


#: the relaxation to E10 is measured where the deviation is small enough to be linear
#: (below RELAX_CAP of the surface velocity) and well above the solve tolerance (above
#: RELAX_FLOOR), on at least RELAX_POINTS output times; it matches E11 within RELAX_TOL
RELAX_CAP, RELAX_FLOOR, RELAX_POINTS, RELAX_TOL = 1e-2, 1e-7, 4, 0.01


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


def no_window_reason(row, opts):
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
    dt = float(stepping.SOLVER.options.merge(scene, {})["dt"])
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
