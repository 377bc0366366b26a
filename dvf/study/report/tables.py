"""The text tables: ``dvf fit``'s plain-text table and the report's Markdown tables.

Both read a fits dataset only. The plain table fits in :data:`TABLE_WIDTH`
columns, with each verdict's reason as a numbered note below it.
"""

import itertools
import textwrap

import numpy as np

from ..fit import with_omitted

def fmt(x, digits=4):
    if isinstance(x, str):
        return x
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def point_keys(fits, var):
    """The columns that name a grid point of ``fits[var]``: each of its dimensions, then
    the coordinates that ride along it (a ``[zip]``'s partners)."""
    keys = []
    for dim in fits[var].dims:
        keys.append(dim)
        keys += [name for name in fits.coords if name != dim and fits[name].dims == (dim,)]
    return keys


def table_rows(fits):
    """One dict per grid point: the grid values (and their [zip] partners) and the main
    fitted numbers."""
    fits = with_omitted(fits)
    dims = list(fits["beta"].dims)
    rows = []
    for point in itertools.product(*[fits[k].values.tolist() for k in dims]):
        sub = fits.sel(dict(zip(dims, point))) if dims else fits
        row = {k: sub[k].item() for k in point_keys(fits, "beta")}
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
    keys = point_keys(fits, "flow_regime")
    slope = ["theta"] if "tilt" in keys else []  # the slope from horizontal
    head = keys + slope + ["regime", "predicted", "v_s (m/s)", "E10", "error", "tau (s)",
                           "E11 at dt", "arrest (s)", "T (s)", "max I"]
    lines = []
    for r in flow_points(fits):
        point = [r[k].item() for k in keys]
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


def flow_points(fits):
    """The fits of each grid point of the flow table, in grid order."""
    dims = list(fits["flow_regime"].dims)
    for point in itertools.product(*[fits[k].values.tolist() for k in dims]):
        yield fits.sel(dict(zip(dims, point))) if dims else fits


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
                       ("inertial_number_note", "(!)"),
                       ("prediction_note", "prediction")):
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
    keys = point_keys(fits, "beta")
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
    if (np.asarray(fits["ci_method"].values) == "slope_range").any():
        legend.append("range: one member, or members that are all the same (a deterministic "
                      "profile): the range of the local slopes over the window, not a "
                      "confidence interval")
    below = legend + [f"[{n}] {why}" for why, n in notes.items()] + scaling_lines(fits) \
        + reason_lines(fits)
    out = _columns(head, lines) + _wrapped(below)
    if flow:
        out += ["", format_flow_table(fits, notes=False)]
    return "\n".join(out)


def window_text(fits, conf):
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


def markdown_table(fits, conf, pipe=False):
    keys = point_keys(fits, "beta")
    rows = table_rows(fits)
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
            fmt(r["beta"]), interval_text(r), fmt(r["beta_predicted"]),
            verdict_text(r),
            f"{fmt(r['window_start'], 3)} - {fmt(r['window_end'], 3)}{window_mark(r)}",
            str(int(r["members_used"]))]
        if has_pref:
            cells += [fmt(r["prefactor"]),
                      interval_text(r, "prefactor_ci_low", "prefactor_ci_high"),
                      fmt(r["prefactor_predicted"]),
                      fmt(r["prefactor_paper"])]
        cells += [fmt(r["convergence_time_median"]),
                  f"[{fmt(r['convergence_time_ci_low'])}, {fmt(r['convergence_time_ci_high'])}]",
                  fmt(r["nonconverged_fraction"], 3)]
        if has_e2:
            cells += [fmt(r["convergence_time_predicted"]),
                      fmt(r["convergence_time_max_rel_error"], 2)]
        if has_e8:
            cells += [fmt(r["critical_depth"]), fmt(r["onset_layers_predicted"]),
                      fmt(r["onset_layers_paper"]), fmt(r["onset_layers"])]
        out.append("| " + " | ".join(cells) + " |")
    lines = scaling_lines(fits, fmt)
    if lines:
        out += [""] + [f"- {line}" for line in lines]
    return "\n".join(out)


def flow_markdown(fits):
    """The flow table of ``dvf fit`` (mu(I) inclines) as Markdown."""
    keys = point_keys(fits, "flow_regime")
    slope = ["theta (deg)"] if "tilt" in keys else []
    head = keys + slope + ["regime", "predicted", "v_surface (m/s)", "E10 (m/s)",
                           "profile error", "tau (s)", "E11 at dt (s)", "arrest (s)",
                           "T median (s)", "max I"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in flow_points(fits):
        point = [r[k].item() for k in keys]
        theta = [fmt(90.0 - point[keys.index("tilt")])] if slope else []
        out.append("| " + " | ".join([str(v) for v in point] + theta
                                     + flow_cells(r, fmt)) + " |")
    return "\n".join(out)


def notes(fits, pipe=False, left_out=""):
    """The notes under the table; ``left_out``: the growth left out (said above)."""
    notes = [f"- {line}" for line in reason_lines(fits)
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
