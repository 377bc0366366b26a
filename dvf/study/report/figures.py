"""The report's PNG figures: growth curves and local slopes, convergence-time survival,
median T against N, and for mu(I) inclines the steady profiles and the regimes.
"""

import itertools
import textwrap
import warnings

import numpy as np
from scipy import stats

from .. import theory, windows


MAX_CURVES = 48  # grid points drawn per figure (the table always has them all)


MAX_PANELS = 6  # panels of the growth figure


def _label(keys, point):
    return ", ".join(f"{k}={v}" for k, v in zip(keys, point)) or "all"


def _panels(keys, points, per_panel=8):
    """``[(title, point indices)]``: one panel, or one per combination of the grid keys
    other than ``layers`` where more than ``per_panel`` curves would share one."""
    facet = [k for k in keys if k != "layers"]
    if len(points) <= per_panel or not facet:
        return [("", list(range(len(points))))]
    groups = {}
    for p, point in enumerate(points):
        at = tuple(v for k, v in zip(keys, point) if k in facet)
        groups.setdefault(at, []).append(p)
    return [(_label(facet, at), members) for at, members in groups.items()][:MAX_PANELS]


def _styles(keys, points, plt):
    """(colour, line style) per point of a panel: colour by layer count where it is
    swept (light to dark), else by position; line style by profile kind."""
    kinds = sorted({v for point in points for k, v in zip(keys, point) if k == "profile_kind"})
    dash = dict(zip(kinds, ["-", "--", ":", "-."] * 4))
    if "layers" in keys:
        ns = sorted({point[keys.index("layers")] for point in points})
        shade = {n: 0.85 * (1 - i / max(len(ns) - 1, 1)) for i, n in enumerate(ns)}
        colors = [plt.cm.viridis(shade[point[keys.index("layers")]]) for point in points]
    else:
        colors = [plt.cm.tab10(i % 10) for i in range(len(points))]
    styles = [dash.get(dict(zip(keys, point)).get("profile_kind"), "-") for point in points]
    return list(zip(colors, styles))


def _band(y, confidence, resamples, seed):
    """Percentile bootstrap band of the ensemble mean at every time (members resampled)."""
    if y.shape[0] < 2:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # times where no member has the length
        res = stats.bootstrap((y,), np.nanmean, axis=0, vectorized=True, method="percentile",
                              confidence_level=confidence, n_resamples=min(resamples, 500),
                              rng=np.random.default_rng(seed))
    return res.confidence_interval.low, res.confidence_interval.high


def figures(ds, fits, sw, folder, echo):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    obs = fits.attrs["observable"]
    conf = float(fits.attrs["confidence"])
    t = ds["t"].values
    points = sw.points()[:MAX_CURVES]
    keys = sw.dims
    files = {}
    if growth_left_out(sw):
        _convergence_figure(ds, sw, keys, points, plt, folder, files)
        return _later_figures(ds, fits, sw, keys, plt, folder, files, echo)

    panels = _panels(keys, points)
    ncol = min(len(panels), 3)
    nrow = -(-len(panels) // ncol)
    single = len(panels) == 1
    fig, axes = plt.subplots(2 * nrow, ncol, figsize=(8, 9) if single else (4.8 * ncol, 7 * nrow),
                             sharex=True, squeeze=False)
    for a in axes.ravel()[2 * len(panels) if single else 0:]:
        a.set_visible(single)
    for q, (title, members) in enumerate(panels):
        ax = axes[2 * (q // ncol), q % ncol]
        axs = axes[2 * (q // ncol) + 1, q % ncol]
        ax.set_visible(True)
        axs.set_visible(True)
        styles = _styles(keys, [points[p] for p in members], plt)
        preds = set()
        for p, (color, ls) in zip(members, styles):
            point = points[p]
            sel = dict(zip(keys, point))
            sub = ds.sel(sel) if sel else ds
            scene = sw.scene(p)
            y = windows.lengths(sub, obs, scene.layers)
            ybar = windows.ensemble_mean(y)
            ok = (t > 0) & (ybar > 0)
            label = _label([k for k in keys if k not in title], [v for k, v in zip(keys, point)
                                                                 if k not in title])
            ax.loglog(t[ok], ybar[ok], color=color, ls=ls, lw=1.2, label=label)
            band = _band(y, conf, int(fits.attrs["resamples"]), p)
            if band is not None:
                lo, hi = band
                good = ok & (lo > 0)
                ax.fill_between(t[good], lo[good], hi[good], color=color, alpha=0.25, lw=0)
            f = fits.sel(sel) if sel else fits
            beta = f["beta"].item()
            slopes = windows.local_slopes(t, np.where(ok, ybar, np.nan))
            axs.semilogx(t, slopes, color=color, ls=ls, lw=1)
            if np.isfinite(beta):
                t0, t1 = f["window_start"].item(), f["window_end"].item()
                inwin = (t >= t0) & (t <= t1) & ok
                a = np.exp(np.mean(np.log(ybar[inwin]) - beta * np.log(t[inwin])))
                tt = np.array([t0, t1])
                ax.loglog(tt, a * tt ** beta, color=color, lw=4, alpha=0.45)
                # the window, at the fitted beta, with its interval as a band
                axs.plot(tt, [beta, beta], color=color, lw=4, alpha=0.7, solid_capstyle="butt")
                lo_b, hi_b = f["beta_ci_low"].item(), f["beta_ci_high"].item()
                if np.isfinite(lo_b) and np.isfinite(hi_b):
                    axs.fill_between(tt, lo_b, hi_b, color=color, alpha=0.2, lw=0)
            pred = f["beta_predicted"].item()
            if np.isfinite(pred) and pred not in preds:
                preds.add(pred)
                # a wide grey line behind the curves: unlike any curve's style (dashed
                # profile kinds included)
                axs.axhline(pred, color="0.55", lw=4, alpha=0.45, zorder=0)
                axs.annotate(f"predicted {pred:.3g}", (t[t > 0][0], pred), fontsize=7,
                             va="bottom")
        ax.set_title(title or f"growth of {obs}", fontsize=9)
        ax.legend(fontsize=6 if len(members) > 8 else 7, ncol=2 if len(members) > 8 else 1)
        if q % ncol == 0:
            ax.set_ylabel(f"{obs} (layers), ensemble mean")
            axs.set_ylabel("local slope d log y / d log t")
        axs.set_xlabel("time (s)")
        axs.tick_params(labelbottom=True)
    # wrapped to the figure's width (about 14 characters an inch at this size)
    caption = (f"{obs}: {int(100 * conf)}% bootstrap band; thick lines: fit in its window "
               "(below: at the fitted beta, shaded its interval); wide grey lines: "
               "predictions")
    fig.suptitle(textwrap.fill(caption, int(14 * fig.get_figwidth())), fontsize=9)
    fig.tight_layout()
    files["growth"] = "growth.png"
    fig.savefig(folder / files["growth"], dpi=110)
    plt.close(fig)
    _convergence_figure(ds, sw, keys, points, plt, folder, files)
    return _later_figures(ds, fits, sw, keys, plt, folder, files, echo)


def growth_left_out(sw):
    """Why the report leaves plug growth out ('' where some grid point has it)."""
    reasons = set()
    for p in range(len(sw.points())):  # stops at the first point that has growth
        reason = theory.growth_reason(sw.scene(p))
        if not reason:
            return ""
        reasons.add(reason)
    return "; ".join(sorted(reasons))


def _convergence_figure(ds, sw, keys, points, plt, folder, files):
    """Survival curves of the members' convergence times (Kaplan-Meier)."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    drawn = 0
    t_end = float(ds["t"].values[-1])
    firsts = ds["convergence_time"].values
    firsts = firsts[np.isfinite(firsts) & (firsts > 0)]
    left = firsts.min() / 1.5 if firsts.size else t_end / 100  # where every curve starts
    for p, (point, (color, ls)) in enumerate(zip(points, _styles(keys, points, plt))):
        sel = dict(zip(keys, point))
        T = (ds.sel(sel) if sel else ds)["convergence_time"].values.ravel()
        conv = T[np.isfinite(T) & (T > 0)]
        censored = int(np.sum(~np.isfinite(T)))
        if conv.size:
            km = stats.ecdf(stats.CensoredData(uncensored=conv, right=np.full(censored, t_end)))
            q, prob = km.sf.quantiles, km.sf.probabilities
        elif censored:  # none converged: survival 1 up to t_end, drawn, not left out
            q, prob = np.array([t_end]), np.array([1.0])
        else:
            continue
        ax.step(np.r_[left, q], np.r_[1.0, prob], where="post", color=color, ls=ls,
                label=f"{_label(keys, point)} ({censored} of {T.size} not by t_end)")
        drawn += 1
    ax.axvline(t_end, color="k", ls="--", lw=1)
    ax.text(t_end, 1.02, " t_end", fontsize=8, va="bottom", ha="right")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("fraction of members not yet one cluster")
    ax.set_title("survival of more than one cluster (Kaplan-Meier; members not converged by "
                 "t_end censored there)", fontsize=9)
    if drawn:
        ax.set_xscale("log")
        ax.set_ylim(0, 1.08)
        ax.legend(fontsize=6 if drawn > 8 else 7, ncol=2 if drawn > 8 else 1)
    else:
        ax.text(0.5, 0.5, "no convergence times in this dataset", ha="center",
                va="center", transform=ax.transAxes)
    fig.tight_layout()
    files["convergence"] = "convergence.png"
    fig.savefig(folder / files["convergence"], dpi=110)
    plt.close(fig)


def _later_figures(ds, fits, sw, keys, plt, folder, files, echo):
    """The scaling of T with N, and the mu(I) profiles and regimes, where they apply."""
    conf = float(fits.attrs["confidence"])
    # T against N where some N has a median T (with none, the axes have nothing to show)
    if "convergence_exponent" in fits and np.isfinite(
            fits["convergence_time_median"].values).any():
        others = [k for k in keys if k != "layers"]
        ns = np.asarray(sw.values[keys.index("layers")], float)
        fig, ax = plt.subplots(figsize=(8.5, 4.5))
        med = fits["convergence_time_median"]
        lo, hi = fits["convergence_time_ci_low"], fits["convergence_time_ci_high"]
        for combo in itertools.product(*[sw.values[keys.index(k)] for k in others]):
            sel = dict(zip(others, combo))
            m = med.sel(sel).values if sel else med.values
            err = np.array([m - (lo.sel(sel).values if sel else lo.values),
                            (hi.sel(sel).values if sel else hi.values) - m])
            a = fits["convergence_exponent"].sel(sel).item() if sel else \
                fits["convergence_exponent"].item()
            err = np.where(np.isfinite(err), err, 0.0)  # an end beyond t_end is not drawn
            exponent = f"T ~ N^{a:.3g}" if np.isfinite(a) else "no exponent (see the table)"
            # the medians as points, and the fitted power law as the line
            drawn = ax.errorbar(ns, m, yerr=err, marker="o", ls="none", capsize=3,
                                label=f"{_label(others, combo)}: {exponent}")
            ok = np.isfinite(m) & (m > 0)
            if np.isfinite(a) and ok.sum() >= 2:
                scale = np.exp(np.mean(np.log(m[ok]) - a * np.log(ns[ok])))
                ax.plot(ns[ok], scale * ns[ok] ** a, color=drawn[0].get_color(), lw=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("layers N")
        ax.set_ylabel("median convergence time (s)")
        ax.set_title(f"median T against N ({int(100 * conf)}% intervals)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        files["scaling"] = "scaling.png"
        fig.savefig(folder / files["scaling"], dpi=110)
        plt.close(fig)
    if _steady_profiles(ds, sw, keys, plt, folder / "profile.png"):
        files["profile"] = "profile.png"
    if _regimes(ds, fits, sw, keys, plt, folder / "regimes.png"):
        files["regimes"] = "regimes.png"
    echo(f"figures: {', '.join(files.values())}")
    return files


def _steady_profiles(ds, sw, keys, plt, path):
    """mu(I) inclines in their steady regime: the velocity profile at t_end (member mean)
    against depth, beside the steady profile of E10 (with its stuck cap under a lid);
    False if there is none."""
    if "velocity" not in ds:
        return False
    shown = []
    for p, point in enumerate(sw.points()):
        expect = theory.steady_incline(sw.scene(p))
        if expect is not None:
            shown.append((p, point, expect))
    if not shown:
        return False
    fig, ax = plt.subplots(figsize=(8.5, 4.5))
    for k, (p, point, expect) in enumerate(shown[:MAX_CURVES]):
        sel = dict(zip(keys, point))
        n = expect.size
        v = (ds.sel(sel) if sel else ds)["velocity"].isel(t=-1).values[:, :n].mean(axis=0)
        depth = np.arange(n)  # layers below layer 1, the free surface
        color = plt.cm.viridis(0.85 * k / max(len(shown) - 1, 1))
        ax.plot(depth, expect, color=color, lw=1.2, label=_label(keys, point))
        ax.plot(depth, v, "o", color=color, ms=3, mfc="none")
    ax.set_xlabel("depth below the free surface (layers)")
    ax.set_ylabel("velocity at t_end (m/s)")
    ax.set_yscale("log")
    ax.set_title("steady mu(I) flow: lines E10 (discrete Bagnold; a stuck cap under a lid), "
                 "circles measured at t_end", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _same_but_tilt(a, b):
    """Whether scenes ``a`` and ``b`` have the same layers, coefficients, lid and grain
    scale (they may differ in tilt)."""
    return (a.layers == b.layers and a.width == b.width and a.gravity == b.gravity
            and a.grain_size == b.grain_size and a.solid_fraction == b.solid_fraction
            and a.pressure[0] == b.pressure[0]
            and all(np.array_equal(getattr(a, k), getattr(b, k))
                    for k in ("mass", "mu_s", "mu_2", "i_0")))


#: colours of the three regimes of a mu(I) incline (and of a flow not yet settled)
REGIME_COLORS = {"arrest": "tab:blue", "steady": "tab:green", "accelerating": "tab:red",
                 "transient": "tab:orange"}


def _regimes(ds, fits, sw, keys, plt, path):
    """mu(I) inclines over the slope: the three regimes in one figure, the surface
    velocity against time at each slope (left) and at t_end against the slope beside
    E10 and the regime boundaries (right); False unless 3 or more points are such
    inclines with velocities kept."""
    if "velocity" not in ds or "flow_regime" not in fits:
        return False
    shown = []
    for p, point in enumerate(sw.points()):
        scene = sw.scene(p)
        if theory.incline_regime(scene) is not None:
            shown.append((point, scene))
    if len(shown) < 3:
        return False
    t = ds["t"].values
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8))
    floor = np.inf
    ends, still = [], []
    for point, scene in shown:
        sel = dict(zip(keys, point))
        v = (ds.sel(sel) if sel else ds)["velocity"].values[:, :, 0].mean(axis=0)
        regime = str((fits.sel(sel) if sel else fits)["flow_regime"].item())
        theta = 90.0 - scene.tilt
        moving = v > 0
        left.plot(t[moving], v[moving], color=REGIME_COLORS.get(regime, "k"), lw=1.2)
        if moving.any():
            floor = min(floor, v[moving].min())
        if moving.sum() > 1:
            left.annotate(f"{theta:g}", (t[moving][-1], v[moving][-1]), fontsize=6,
                          xytext=(2, 0), textcoords="offset points", va="center")
        else:
            still.append(theta)
        ends.append((theta, v[-1], regime))
    if still:
        # under the axis label, where no curve runs through it
        left.text(0.5, -0.2, "at rest by the first output time: theta = "
                  + ", ".join(f"{x:g}" for x in sorted(still)) + " deg (arrest times: fits)",
                  transform=left.transAxes, fontsize=7, color=REGIME_COLORS["arrest"],
                  ha="center", va="top")
    left.set_yscale("log")
    left.set_xlabel("time (s)")
    left.set_ylabel("surface velocity (m/s), member mean")
    left.set_title("each slope theta (deg, at the curve's end) against time", fontsize=9)
    base = shown[0][1]
    # the E10 curve and the regime bands hold for the layers, coefficients and lid of the
    # first point: drawn only where the points differ in slope alone
    alike = all(_same_but_tilt(base, scene) for _, scene in shown)
    lo_s, lo_2 = theory.incline_boundaries(base)
    lo_2 = 90.0 if np.isnan(lo_2) else lo_2
    thetas = np.array([e[0] for e in ends])
    if alike:
        x = np.linspace(lo_s, lo_2, 400)[1:-1]
        right.plot(x, theory.incline_surface(base, x), color="k", lw=1, label="E10 (steady)")
    floor = floor if np.isfinite(floor) else 1e-3
    for theta, v_end, regime in ends:
        right.plot(theta, v_end if v_end > 0 else floor, "v" if v_end <= 0 else "o",
                   color=REGIME_COLORS.get(regime, "k"), ms=6)
    for name, color in REGIME_COLORS.items():
        if any(e[2] == name for e in ends):
            right.plot([], [], "v" if name == "arrest" else "o", color=color,
                       label=name + (" (drawn at the floor: at rest)" if name == "arrest"
                                     else ""))
    lid = float(base.pressure[0]) > 0.0
    if alike:
        span = (min(thetas.min(), lo_s) - 1, max(thetas.max(), lo_2) + 1)
        right.axvspan(span[0], lo_s, color=REGIME_COLORS["arrest"], alpha=0.08, lw=0)
        right.axvspan(lo_s, lo_2, color=REGIME_COLORS["steady"], alpha=0.08, lw=0)
        right.axvspan(lo_2, span[1], color=REGIME_COLORS["accelerating"], alpha=0.08, lw=0)
        for at, name in ((lo_s, "arrest | steady" if lid else "atan mu_s"),
                         (lo_2, "steady | accel." if lid else "atan mu_2")):
            right.axvline(at, color="k", ls=":", lw=1)
            right.text(at, 1.01, f"{name} = {at:.2f}", transform=right.get_xaxis_transform(),
                       fontsize=7, ha="center", va="bottom")
        right.set_xlim(*span)
    else:
        right.set_title("the points differ in more than the slope: no E10 curve or bands",
                        fontsize=8)
    right.set_yscale("log")
    right.set_xlabel("slope theta from horizontal (deg)")
    right.set_ylabel("surface velocity at t_end (m/s)")
    right.legend(fontsize=7, loc="upper left")
    lid_text = (f"; lid P = {float(base.pressure[0]):g} Pa: the boundaries are where the "
                "bottom's stress ratio reaches mu_s and mu_2" if lid and alike else "")
    # wrapped to the figure's width (about 12 characters an inch at this size)
    fig.suptitle(textwrap.fill("mu(I) incline: arrest, steady flow (E10), acceleration "
                               f"(colour: the regime measured){lid_text}",
                               int(12 * fig.get_figwidth())), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
