"""Quick looks at any dvf dataset (``dvf plot``): the most useful view in one labelled figure.

- a ``dvf run`` dataset: the velocity profile at a few output times (light to dark),
  or, given a variable on ``t``, that variable against time;
- a sweep dataset: the ensemble mean of a per-member variable against time, one line
  per grid point (default ``extremal_plug_width``, log-log), or a per-member scalar
  (``convergence_time``, ``wall_time``, ...) against the first swept key;
- a fits dataset: ``beta`` with its interval (or another fitted number) against the
  first swept key, one line per combination of the others.

String coordinates (``profile_kind``) label lines; ``sel`` picks values of any
dimension first (``{"profile_kind": "white", "layers": 1000}``, numbers nearest).
"""

import itertools

import numpy as np

from ..errors import InputError

#: grid points drawn as lines at most (the others are named in the title)
MAX_LINES = 12


def kind_of(ds):
    """``run``, ``sweep`` or ``fits``: what kind of dvf dataset ``ds`` is."""
    if "fit_options" in ds.attrs or "beta" in ds:
        return "fits"
    if ds.attrs.get("sweep"):
        return "sweep"
    if "velocity" in ds or "cluster_count" in ds:
        return "run"
    raise InputError("DATASET", "not a dvf run, sweep or fits dataset")


def select(ds, sel):
    """``ds`` at the values ``sel`` gives (name -> value) of its dimensions: each one of
    the dimension's values (to 1e-9 relative), except an output time ``t``, where the
    nearest is taken."""
    for name, value in (sel or {}).items():
        dim = name.replace(".", "_")
        if dim not in ds.dims:
            raise InputError(f"--sel {name}", f"no such dimension; the dataset has "
                             f"{', '.join(d for d in ds.dims) or 'none'}")
        coord = ds[dim]
        number = coord.dtype.kind in "fiu" and isinstance(value, (int, float)) \
            and not isinstance(value, bool)
        if number and dim == "t":  # an output time: the nearest one
            ds = ds.sel({dim: value}, method="nearest")
        elif number and np.isclose(coord.values, value, rtol=1e-9, atol=0.0).any():
            # a grid value (or member, layer) as given, not the nearest of others
            ds = ds.isel({dim: int(np.argmin(np.abs(coord.values - value)))})
        elif value in coord.values.tolist():
            ds = ds.sel({dim: value})
        else:
            raise InputError(f"--sel {name}", f"{value!r} is not one of "
                             f"{', '.join(map(str, coord.values.tolist()))}")
    return ds


def _label(var):
    name = var.attrs.get("long_name", var.name)
    units = var.attrs.get("units")
    return f"{name} ({units})" if units and units != "1" else name


def _lines(var, along):
    """``(label, series)`` over the dimensions of ``var`` other than ``along`` (and
    ``member``), at most :data:`MAX_LINES`."""
    others = [d for d in var.dims if d not in (along, "member")]
    combos = list(itertools.product(*[var[d].values.tolist() for d in others]))
    out = []
    for combo in combos[:MAX_LINES]:
        sub = var.sel(dict(zip(others, combo))) if others else var
        label = ", ".join(f"{d} = {v}" for d, v in zip(others, combo))
        out.append((label, sub))
    return out, len(combos)


def figure(ds, var=None, sel=None, title=None):
    """The figure of ``ds`` (matplotlib, Agg) and the name of what it shows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kind = kind_of(ds)
    ds = select(ds, sel)
    if var is not None and var not in ds:
        names = sorted(n for n in ds.data_vars if ds[n].dtype.kind in "fiub")
        from ..validators import suggestion

        raise InputError("VAR", f"no variable {var!r}{suggestion(var, names)}; this dataset "
                         f"has {', '.join(names)}")
    if var is not None and ds[var].dtype.kind == "f" and not np.isfinite(ds[var].values).any():
        raise InputError("VAR", f"{var} has no finite value here: nothing to draw")
    fig, ax = plt.subplots(figsize=(8.5, 4.8), constrained_layout=True)
    if kind == "run":
        var = var or ("velocity" if "velocity" in ds else "cluster_count")
        shown = _run(ds, var, ax, plt)
    elif kind == "sweep":
        var = var or _sweep_default(ds)
        if var == "velocity":  # the top layer's (plate A's side): a flow's surface
            ds = ds.assign(velocity=ds["velocity"].isel(layer=0).assign_attrs(
                long_name="velocity of layer 1 (at plate A)",
                units=ds["velocity"].attrs.get("units")))
        shown = _sweep(ds, var, ax)
    else:
        var = var or "beta"
        shown = _fits(ds, var, ax)
    picked = [name.replace(".", "_") for name in (sel or {})]  # the values taken, as taken
    if picked:
        shown += " at " + ", ".join(f"{d} = {_value_text(ds[d])}" for d in picked)
    ax.set_title(title or f"{ds.attrs.get('title', 'dvf dataset')}: {shown}", fontsize=10)
    return fig, var


def _value_text(coord):
    """A picked coordinate's value as the title shows it (a time with its units)."""
    value = coord.values.item()
    units = coord.attrs.get("units")
    text = f"{value:.4g}" if isinstance(value, float) else str(value)
    return f"{text} {units}" if units and units != "1" and coord.name == "t" else text


def _sweep_default(ds):
    """What a sweep's plot shows unless told: the top layer's velocity where the sweep kept
    velocities (a flow), else the extremal plug width where it has a value, else the
    cluster count."""
    if "velocity" in ds:
        return "velocity"
    if "extremal_plug_width" in ds and np.isfinite(ds["extremal_plug_width"].values).any():
        return "extremal_plug_width"
    return "cluster_count"


def _run(ds, var, ax, plt):
    v = ds[var]
    if var == "velocity" and "layer" in v.dims and "t" not in v.dims:  # --sel t=...
        ax.plot(ds["layer"].values, v.values, label=f"t = {float(ds['t']):.3g} s")
        ax.set_xlabel(_label(ds["layer"]))
        ax.set_ylabel(_label(v))
        ax.legend(fontsize=8)
        return "velocity profile"
    if var == "velocity" and "layer" in v.dims:
        times = ds["t"].values
        picks = np.unique(np.linspace(0, times.size - 1, min(6, times.size)).round().astype(int))
        for i, k in enumerate(picks):
            ax.plot(ds["layer"].values, v.isel(t=k).values,
                    color=plt.cm.viridis(0.9 * (1 - i / max(len(picks) - 1, 1))),
                    label=f"t = {times[k]:.3g} s")
        ax.set_xlabel(_label(ds["layer"]))
        ax.set_ylabel(_label(v))
        ax.legend(fontsize=8)
        return "velocity profiles (light: early, dark: late)"
    if "t" not in v.dims:
        raise InputError("VAR", f"{var} is not on the time axis t: nothing to draw against time")
    ax.plot(ds["t"].values, v.values, marker=".")
    _time_axes(ax, ds, v)
    return f"{v.attrs.get('long_name', var)} against time"


def _time_axes(ax, ds, v):
    t = ds["t"].values
    if t.size > 2 and t[0] > 0 and t[-1] / t[0] > 100:
        ax.set_xscale("log")
    ax.set_xlabel(_label(ds["t"]))
    ax.set_ylabel(_label(v))


def _sweep(ds, var, ax):
    v = ds[var]
    if "t" in v.dims:
        lines, total = _lines(v, "t")
        for label, sub in lines:
            y = sub.mean("member", skipna=True) if "member" in sub.dims else sub
            ax.plot(ds["t"].values, y.values, label=label or var)
        _time_axes(ax, ds, v)
        positive = np.nanmin(v.values) > 0 if np.isfinite(v.values).any() else False
        if positive and ax.get_xscale() == "log":
            ax.set_yscale("log")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        more = f" (first {MAX_LINES} of {total} points)" if total > MAX_LINES else ""
        return f"mean over members of {v.attrs.get('long_name', var)}{more}"
    grid = [d for d in v.dims if d != "member"]
    if not grid:
        raise InputError("VAR", f"{var} has no swept key to draw against")
    along = grid[0]
    lines, total = _lines(v, along)
    x = ds[along].values
    numeric = x.dtype.kind in "fiu"
    for label, sub in lines:
        y = sub.median("member", skipna=True) if "member" in sub.dims else sub
        ax.plot(x if numeric else np.arange(x.size), y.values, marker="o", label=label or var)
    if not numeric:
        ax.set_xticks(np.arange(x.size), [str(s) for s in x])
    ax.set_xlabel(_label(ds[along]))
    ax.set_ylabel(_label(v) + " (median over members)")
    if numeric and x.size > 2 and x.min() > 0 and x.max() / x.min() > 30:
        ax.set_xscale("log")
    if len(lines) > 1:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return f"{v.attrs.get('long_name', var)} against {along}"


def _fits(ds, var, ax):
    v = ds[var]
    grid = list(v.dims)
    if not grid:
        ax.plot([0], [float(v)], "o")
        return var
    along = "layers" if "layers" in grid else grid[0]
    lines, _ = _lines(v, along)
    x = ds[along].values
    numeric = x.dtype.kind in "fiu"
    xs = x if numeric else np.arange(x.size)
    lo, hi = f"{var}_ci_low", f"{var}_ci_high"
    for i, (label, sub) in enumerate(lines):
        line, = ax.plot(xs, sub.values, marker="o", label=label or var)
        if lo in ds and hi in ds:
            others = {d: sub[d].item() for d in sub.coords if d in ds[lo].dims and d != along}
            ax.fill_between(xs, ds[lo].sel(others).values, ds[hi].sel(others).values,
                            color=line.get_color(), alpha=0.15, lw=0)
    pred = f"{var}_predicted"
    if pred in ds and np.isfinite(ds[pred].values).any():
        for label, sub in _lines(ds[pred], along)[0]:
            ax.plot(xs, sub.values, color="0.5", lw=3, alpha=0.5, zorder=0)
        ax.plot([], [], color="0.5", lw=3, alpha=0.5, label="predicted")
    if not numeric:
        ax.set_xticks(xs, [str(s) for s in x])
    elif x.size > 2 and x.min() > 0 and x.max() / x.min() > 30:
        ax.set_xscale("log")
    ax.set_xlabel(_label(ds[along]))
    ax.set_ylabel(_label(v) + (" (shaded: its interval)" if lo in ds else ""))
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return f"{v.attrs.get('long_name', var)} against {along}"
