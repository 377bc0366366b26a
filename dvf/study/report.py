"""Markdown reports with PNG figures from a sweep dataset and its fits (``dvf report``).

Figures: log-log growth curves of the fitted length with a bootstrap band
(percentile, over members) and the fit line drawn over its window; below them
the local slopes with each window drawn at its fitted beta (shaded: its
interval) and the predictions, one panel per combination of the keys other
than ``layers`` where more than 8 curves would share one, colour by layer count
and line style by profile kind; Kaplan-Meier survival curves of the convergence
time with ``t_end`` marked; median ``T`` against ``N`` where ``layers`` is swept. Then a table of every
fitted number with its interval, window, member count and prediction.
"""

import itertools
import os
import tempfile
import textwrap
import warnings
from pathlib import Path

import numpy as np
from scipy import stats

from ..errors import InputError
from . import fit as fit_mod, theory
from .sweep import grid_of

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


def _figures(ds, fits, sw, folder, echo):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    obs = fits.attrs["observable"]
    conf = float(fits.attrs["confidence"])
    t = ds["t"].values
    points = sw.points()[:MAX_CURVES]
    keys = sw.dims
    files = {}
    if _growth_left_out(sw):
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
            y = fit_mod.lengths(sub, obs, scene.layers)
            ybar = fit_mod.ensemble_mean(y)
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
            slopes = fit_mod.local_slopes(t, np.where(ok, ybar, np.nan))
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


def _growth_left_out(sw):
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


#: how the report names each solver
SOLVER_TEXT = {"event": "the exact event-driven solver",
               "stepping": "the implicit time-stepping solver",
               "regularized": "the regularized ODE solver"}


def _has_pipe(sw):
    """Whether any point of the sweep is a pipe (swept, or in its base)."""
    return any(sw.scene(p).geometry == "pipe" for p in range(len(sw.points())))


def _solvers_text(sw):
    """The solvers the sweep's points ran, in words."""
    names = sorted({sw.scene(p).solver for p in range(len(sw.points()))})
    return " and ".join(SOLVER_TEXT.get(n, f"the {n} solver") for n in names)


def _g(x, digits=4):
    return fit_mod.fmt(x, digits)


#: the files a report writes into its folder
REPORT_FILES = ("report.md", "growth.png", "convergence.png", "scaling.png", "profile.png",
                "regimes.png")


def _marker(ds):
    """The first line of a report: which sweep it is of (a comment in Markdown)."""
    return f"<!-- dvf report of sweep_sha256 {ds.attrs.get('sweep_sha256')} -->"


def claim_folder(folder, ds, inputs=(), overwrite=False, option="-o"):
    """Refuse a report folder where a report of ``ds`` would replace anything but a
    report of the same sweep (:func:`dvf.outputs.claim_folder`)."""
    from ..outputs import claim_folder as claim, first_line_is

    folder = Path(folder)
    marker = _marker(ds)
    return claim(folder, REPORT_FILES, lambda path: first_line_is(folder / "report.md", marker),
                 option, inputs, overwrite)


def open_fits(path, ds, option="--fits"):
    """The fits file at ``path``, refused unless it is a fits file of ``ds``'s sweep."""
    import xarray as xr

    from ..outputs import read_dataset_facts

    if not Path(path).is_file():
        raise InputError(option, f"{path}: no such file")
    facts = read_dataset_facts(path)
    if facts is None:
        raise InputError(option, f"{path} cannot be read as netCDF (not a fits file, or "
                         "truncated)")
    attrs, names = facts
    if "ci_method" not in names or "observable" not in attrs:
        raise InputError(option, f"{path} is not a fits file of `dvf fit`")
    if attrs.get("sweep_sha256") != ds.attrs.get("sweep_sha256"):
        raise InputError(option, f"{path} holds fits of another sweep (SHA-256 "
                         f"{str(attrs.get('sweep_sha256'))[:12]}..., the dataset's is "
                         f"{str(ds.attrs.get('sweep_sha256'))[:12]}...)")
    with xr.open_dataset(path) as f:
        return f.load()


def write_report(ds, fits, folder, title=None, echo=print, intro=""):
    """Write ``report.md`` and its PNG figures into ``folder``; returns the report's path.

    Everything is made in a temporary folder beside it and moved in at the end, so an
    error or an interrupt leaves the folder as it was."""
    folder = Path(folder)
    parent = folder.parent if str(folder.parent) else Path(".")
    with tempfile.TemporaryDirectory(prefix=f".{folder.name}.", suffix=".part",
                                     dir=parent) as tmp:
        made = _write_report(ds, fits, Path(tmp), title, echo, intro)
        folder.mkdir(exist_ok=True)
        for name in made:
            os.replace(Path(tmp) / name, folder / name)
    return folder / "report.md"


def _write_report(ds, fits, folder, title, echo, intro):
    """Write the report into ``folder``; returns the names of the files it made."""
    sw = grid_of(ds)
    fits = fit_mod.with_omitted(fits)
    files = _figures(ds, fits, sw, folder, echo)
    conf = int(round(100 * float(fits.attrs["confidence"])))
    obs = fits.attrs["observable"]
    runs = len(sw.points()) * sw.members
    lines = [_marker(ds), f"# {title or 'dvf report: sweep ' + sw.name}", ""]
    if intro:
        lines += [intro, ""]
    lines += [
        "## What was run", "",
        f"Sweep `{sw.name}`: {len(sw.points())} grid point(s) x {sw.members} member(s) = "
        f"{runs} runs of {_solvers_text(sw)}, master seed {sw.seed}; dvf "
        f"{ds.attrs.get('dvf_version', '?')}; command `{ds.attrs.get('history', '?')}`.",
        "Grid: " + ("; ".join(f"`{k}` = {v}" for k, v in zip(sw.keys, sw.values)) or "none")
        + ".", "",
        "Sweep file (its SHA-256 is `" + sw.digest + "`):", "", "```toml",
        sw.text.rstrip(), "```", ""]
    left_out = _growth_left_out(sw)
    if left_out:
        lines += [f"Plug growth is left out: {left_out}.", ""]
    else:
        lines += [
            "## Plug growth", "",
            f"Fitted length: `{obs}` ({fit_mod.LENGTHS[obs]}), ensemble mean over members, "
            "fitted in log-log over the window shown. " + _window_text(fits, conf), "",
            f"![growth curves and local slopes]({files['growth']})", ""]
    lines += [
        "## Convergence time", "",
        "Time until the stack is a single cluster. Members not converged by `t_end` are "
        "censored there: the survival curves below (Kaplan-Meier) keep them, and the "
        "median counts them as later than every member that converged (so it is NaN when "
        "half or more are censored); mean and standard deviation are of the converged "
        "members only. The exponent of median T against N needs at least three N with "
        "less than half censored.", "",
        f"![survival curves of the convergence time]({files['convergence']})", ""]
    lines += [f"- {line}" for line in fit_mod.reason_lines(fits)
              if line.startswith("no median T")] + [""]
    if "scaling" in files:
        lines += [f"![median T against N]({files['scaling']})", ""]
    if "profile" in files:
        lines += ["## Steady mu(I) flow", "",
                  "Where theory predicts a steady flow (a rough plate B, and at some "
                  "interface a stress ratio r_j between mu_s and mu_2), the velocity "
                  "profile at `t_end` beside the steady profile of E10: with a free "
                  "surface the discrete Bagnold profile, under a lid each interface at the "
                  "I its own r_j gives, and a stuck cap where r_j < mu_s (docs/model.md); "
                  "`flow_regime`, `profile_error` and `profile_exponent` in the fits say "
                  "how close it came.", "",
                  f"![steady profiles beside E10]({files['profile']})", ""]
    if "regimes" in files:
        lines += ["## The three regimes of a mu(I) incline", "",
                  "Surface velocity against time at each slope, and at `t_end` against the "
                  "slope beside E10, coloured by the regime `dvf fit` measured "
                  "(`flow_regime`; its prediction is `flow_regime_predicted`). Near a steady "
                  "state the flow relaxes to it in `relaxation_time`, beside E11.", "",
                  f"![the three regimes]({files['regimes']})", ""]
    pipe = _has_pipe(sw)
    lines += ["## Every fitted number", ""]
    if not left_out:
        lines += [_markdown_table(fits, conf, pipe), ""]
    if "flow_regime" in fits and bool((fits["flow_regime"] != "").any()):
        lines += [_flow_markdown(fits), ""]
    notes = _notes(fits, pipe, left_out)
    if notes:
        lines += ["## Notes", ""] + notes + [""]
    (folder / "report.md").write_text("\n".join(lines))
    return list(files.values()) + ["report.md"]


def _window_text(fits, conf):
    """How the windows and intervals of these fits were made, from what they record."""
    methods = set(np.asarray(fits["ci_method"].values).ravel().tolist())
    if fits.attrs.get("window_rule", "").startswith("given"):
        text = "The window was given (`--window`), not found: its flatness is not tested. "
    else:
        text = ("The window is found from the data: Lepski's rule, anchored at the latest "
                "time where the curve has not yet bent into saturation, grows it back towards early times while its slope stays "
                "within one bootstrap standard error of every shorter window's slope, so "
                "that the crossover at early times is left out (the rule in full is the "
                "fits file's `window_rule`). ")
    parts = []
    if methods & {"bca", "percentile"}:
        label = " or ".join(m.upper() if m == "bca" else m for m in sorted(methods & {"bca", "percentile"}))
        parts.append(f"{conf}% intervals are bootstraps over members ({fits.attrs['resamples']} "
                     f"resamples, {label}) in which the window is chosen anew on every "
                     "resample; on synthetic ensembles with a crossover they contained the "
                     "true exponent in 94-95% of 300 trials, and on real ones (40 "
                     "ensembles of 50 members per N, white noise, random walk and fBm) "
                     "the mean fit of the other ensembles in 91-97% "
                     "(scripts/interval_coverage.py)")
    if "slope_range" in methods:
        parts.append("with one member, or members that are all the same (a deterministic "
                     "profile), the interval is the range of the local slopes over the "
                     "window: how far the lattice makes the slope wander, not a confidence "
                     "interval")
    return text + ("; ".join(parts) + "." if parts else "")


def _markdown_table(fits, conf, pipe=False):
    keys = list(fits["beta"].dims)
    rows = fit_mod.table_rows(fits)
    has_pref = any(np.isfinite(r["prefactor"]) for r in rows)
    has_e2 = any(np.isfinite(r["convergence_time_predicted"]) for r in rows)
    has_e8 = any(np.isfinite(r["onset_layers_predicted"]) for r in rows)
    head = keys + ["beta", f"{conf}% CI", "predicted", "verdict", "window (s)", "members"]
    if has_pref:
        head += ["w^3/t (m^3/s)", f"{conf}% CI", "12 lambda/C", "paper 2 lambda/(3C)"]
    head += ["T median (s)", f"{conf}% CI", "not conv."]
    if has_e2:
        head += ["T from E2 or E12c (median)" if pipe else "T from E2 (median)",
                 "max rel. diff."]
    if has_e8:
        head += ["k* (layers)", "n, E8", "n, paper eq. 9", "n, dvf (top cluster)"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r[k]) for k in keys] + [
            _g(r["beta"]), fit_mod.interval_text(r), _g(r["beta_predicted"]),
            fit_mod.verdict_text(r),
            f"{_g(r['window_start'], 3)} - {_g(r['window_end'], 3)}{fit_mod.window_mark(r)}",
            str(int(r["members_used"]))]
        if has_pref:
            cells += [_g(r["prefactor"]),
                      fit_mod.interval_text(r, "prefactor_ci_low", "prefactor_ci_high"),
                      _g(r["prefactor_predicted"]),
                      _g(r["prefactor_paper"])]
        cells += [_g(r["convergence_time_median"]),
                  f"[{_g(r['convergence_time_ci_low'])}, {_g(r['convergence_time_ci_high'])}]",
                  _g(r["nonconverged_fraction"], 3)]
        if has_e2:
            cells += [_g(r["convergence_time_predicted"]),
                      _g(r["convergence_time_max_rel_error"], 2)]
        if has_e8:
            cells += [_g(r["critical_depth"]), _g(r["onset_layers_predicted"]),
                      _g(r["onset_layers_paper"]), _g(r["onset_layers"])]
        out.append("| " + " | ".join(cells) + " |")
    lines = fit_mod.scaling_lines(fits, _g)
    if lines:
        out += [""] + [f"- {line}" for line in lines]
    return "\n".join(out)


def _flow_markdown(fits):
    """The flow table of ``dvf fit`` (mu(I) inclines) as Markdown."""
    keys = list(fits["flow_regime"].dims)
    slope = ["theta (deg)"] if "tilt" in keys else []
    head = keys + slope + ["regime", "predicted", "v_surface (m/s)", "E10 (m/s)",
                           "profile error", "tau (s)", "E11 at dt (s)", "arrest (s)",
                           "T median (s)", "max I"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r, point in fit_mod.flow_points(fits, keys):
        theta = [_g(90.0 - point[keys.index("tilt")])] if slope else []
        out.append("| " + " | ".join([str(v) for v in point] + theta
                                     + fit_mod.flow_cells(r, _g)) + " |")
    return "\n".join(out)


def _notes(fits, pipe=False, left_out=""):
    """The notes under the table; ``left_out``: the growth left out (said above)."""
    notes = [f"- {line}" for line in fit_mod.reason_lines(fits)
             if not line.startswith("no median T")
             and not (left_out and line.startswith("no growth fit"))]
    if "prefactor_paper" in fits and np.isfinite(fits["prefactor_paper"].values).any():
        notes.append("- The paper's eq. (15) prefactor `2 lambda/(3C)` is 18 times smaller "
                     "than `12 lambda/C` in `w^3/t` (18^(1/3) = 2.62 in `w`): docs/model.md E4 "
                     "corrects a dropped factor 2 and a wrong integration of `w^2 dw = K dt`.")
    if ((fits["window_flat"].values == 0) & (fits["window_points"].values > 0)).any() \
            and not fits.attrs.get(
            "window_rule", "").startswith("given"):
        notes.append("- Rows marked (not flat) had no window longer than the shortest that "
                     "the rule accepts: their beta is an effective slope, not a scaling "
                     "exponent.")
    differs = np.asarray(fits["beta_consistent"].values == 0)
    if differs.any():
        notes.append(f"- {int(differs.sum())} of {int(np.isfinite(fits['beta_consistent'].values).sum())} "
                     "fitted exponents with a prediction exclude it; the verdict column "
                     "says why for each. A finite-size crossover (local slopes still moving "
                     "toward the prediction) is resolved by larger N or by `beta_inf`.")
    if "convergence_time_predicted" in fits and np.isfinite(
            fits["convergence_time_predicted"].values).any():
        notes.append("- `T from E2`: eq. (8) of the paper (docs/model.md E2), "
                     "`rho d/(2 mu_d P) sum_m (v0_m - v0_1)`, "
                     "recomputed member by member from the seeds (the paper's eq. 7 prints "
                     "the velocity difference with the wrong sign; eq. 8 is right).")
        if pipe:
            notes.append("- In a pipe the prediction is E12c (docs/model.md, \"Flow in a "
                         "pipe\"): the largest over the interfaces of the time at which the "
                         "shells inside and outside them would reach one velocity, made "
                         "only where the flow slides on the wall throughout.")
    return notes
