"""Coarsening of rough channels: the extremal-plug growth exponent against roughness H.

    python scripts/coarsening_study.py [-o coarsening-report] [--workers 2] [--restart]
        [--layers 1000 10000 100000] [--members 50] [--hurst 0.2 0.35 0.5 0.65 0.8]

``--layers``, ``--members`` and ``--hurst`` make the run smaller or larger than the
sweep files (which they override: the sweeps as run are written beside the
results). ``--layers 1000 10000 100000 1000000 --members 50`` took 2 min 20 s on
2 cores (2026-12-24); the repository's files, which stop at 10^5, take less.

docs/model.md E9 predicts that extremal plugs (plugs at local velocity extrema)
grow as ``t^(1/(1+H))`` for a self-affine initial profile of roughness ``H``
(white noise ``H = -1/2``: 2; random walk ``H = 1/2``: 2/3). This runs
``sweeps/coarsening.toml`` (white, random walk, smooth, fbm at H = 1/2, over N)
and ``sweeps/coarsening_fbm.toml`` (fbm over H and N), fits both the width and
the spacing of extremal plugs (:mod:`dvf.study.fit`), and writes ``report.md``: the
measured exponents with 95% intervals beside ``1/(1+H)``, a figure of beta
against H, and the full per-sweep reports. It is a measurement: whatever the
numbers are, they are reported. Built only on dvf's public API.
"""

import argparse
import itertools
import re
from pathlib import Path

import numpy as np

from dvf import store
from dvf.study import fit, report
from dvf.study import sweep as sweep_mod

SWEEPS = Path(__file__).resolve().parent.parent / "sweeps"
OBSERVABLES = ("extremal_plug_width", "extremal_plug_spacing")


def hurst_of(sw, p):
    prof = sw.scene(p).profile
    return {"white": -0.5, "random_walk": 0.5, "fbm": prof.get("hurst")}.get(prof["kind"])


def g(x, digits=3):
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def rows_of(sw, fits_by_obs):
    """One row per grid point: kind, H, N, and (beta, CI, window) per observable."""
    rows = []
    for p, point in enumerate(sw.points()):
        sel = dict(zip(sw.dims, point))
        scene = sw.scene(p)
        row = {"kind": scene.profile["kind"], "H": hurst_of(sw, p), "N": scene.layers,
               "members": sw.members}
        for obs, fits in fits_by_obs.items():
            f = fits.sel(sel)
            row[obs] = (f.beta.item(), f.beta_ci_low.item(), f.beta_ci_high.item(),
                        f.window_start.item(), f.window_end.item(), int(f.window_flat.item()),
                        verdict(f))
        rows.append(row)
    return rows


def sized(text, layers=None, members=None, hurst=None):
    """The sweep ``text`` with its grid's layer counts, its members and its fbm H
    replaced (None: as written)."""
    if layers:
        text, n = re.subn(r"(?m)^layers = \[.*\]$", f"layers = {list(layers)}", text)
        assert n == 1, "the sweep's [grid] has no layers line"
    if members:
        text = re.sub(r"(?m)^members = \d+$", f"members = {members}", text)
    if hurst:
        text = re.sub(r'(?m)^"profile.hurst" = \[.*\]$', f'"profile.hurst" = {list(hurst)}',
                      text)
    return text


def verdict(f):
    """agrees / differs (reason) / '' for one grid point's fits."""
    ok = f.beta_consistent.item()
    if not np.isfinite(ok):
        return ""
    return "agrees" if ok == 1 else f"differs: {f.beta_verdict.item()}"


def figure(rows, extrapolated, path):
    """beta against H: every N (the largest drawn strongest), filled where the interval
    contains 1/(1+H) and open where it does not, and beta_inf where there is one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), sharey=True)
    hs = np.linspace(-0.6, 1.0, 100)
    sizes = sorted({r["N"] for r in rows})
    markers = dict(zip(sizes, "os^Dvp"))
    for ax, obs in zip(axes, OBSERVABLES):
        ax.plot(hs, 1 / (1 + hs), "k:", label="1/(1+H)")
        for k, n in enumerate(sizes):
            pts = [r for r in rows if r["N"] == n and r["H"] is not None
                   and np.isfinite(r[obs][0])]
            color = plt.cm.viridis(0.85 * k / max(len(sizes) - 1, 1))
            for agree in (True, False):
                sel = [r for r in pts if r[obs][6].startswith("agrees") == agree]
                if not sel:
                    continue
                h = np.array([r["H"] for r in sel]) + 0.012 * (k - len(sizes) / 2)
                b = np.array([r[obs][0] for r in sel])
                err = np.abs(np.array([[r[obs][0] - r[obs][1], r[obs][2] - r[obs][0]]
                                       for r in sel]).T)
                ax.errorbar(h, b, yerr=err, fmt=markers[n], color=color, capsize=2,
                            mfc=color if agree else "white", ms=5,
                            label=f"N = {n}" + ("" if agree else ", excludes 1/(1+H)"))
        inf = [e for e in extrapolated if e["obs"] == obs and e["H"] is not None
               and np.isfinite(e["beta_inf"])]
        if inf:
            h = np.array([e["H"] for e in inf]) + 0.05
            b = np.array([e["beta_inf"] for e in inf])
            err = np.abs(np.array([[e["beta_inf"] - e["lo"], e["hi"] - e["beta_inf"]]
                                   for e in inf]).T)
            ax.errorbar(h, b, yerr=err, fmt="*", color="C3", ms=9, capsize=3,
                        label="beta_inf (extrapolated in N)")
        ax.set_xlabel("roughness exponent H of the initial profile")
        ax.set_title(f"extremal-plug {obs.replace('extremal_plug_', '')}")
        ax.set_ylim(0, 2.8)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("growth exponent beta (95% interval)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def extrapolations(sw, fits, obs):
    """One dict per combination of the grid keys other than layers: beta_inf and verdict."""
    out = []
    var = fits["beta_inf"]
    for combo in itertools.product(*[fits[k].values.tolist() for k in var.dims]):
        sel = dict(zip(var.dims, combo))
        f = fits.sel(sel) if sel else fits
        p = next(i for i, pt in enumerate(sw.points())
                 if all(dict(zip(sw.dims, pt))[k] == v for k, v in sel.items()))
        ok = f.beta_inf_consistent.item()
        why = f.beta_inf_reason.item()
        out.append({"obs": obs, "kind": sw.scene(p).profile["kind"], "H": hurst_of(sw, p),
                    "beta_inf": f.beta_inf.item(), "lo": f.beta_inf_ci_low.item(),
                    "hi": f.beta_inf_ci_high.item(),
                    "verdict": why or ("" if not np.isfinite(ok) else
                                       "agrees" if ok == 1 else "differs")})
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="coarsening-report")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--restart", action="store_true",
                    help="discard parts left by a different version of a sweep file")
    ap.add_argument("--layers", type=int, nargs="+", default=None,
                    help="layer counts of both grids (default: the sweep files')")
    ap.add_argument("--members", type=int, default=None, help="members per grid point")
    ap.add_argument("--hurst", type=float, nargs="+", default=None,
                    help="fbm roughness exponents (default: the sweep file's)")
    args = ap.parse_args()
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    runs = []
    for name in ("coarsening", "coarsening_fbm"):
        src = folder / f"{name}.toml"  # the sweep as run, beside its results
        src.write_text(sized((SWEEPS / f"{name}.toml").read_text(), args.layers,
                             args.members, args.hurst))
        runs.append(sweep_mod.run_file(src, folder / f"{name}.nc", workers=args.workers,
                                       restart=args.restart,
                                       history=f"scripts/coarsening_study.py ({name})"))
    rows, extrapolated = [], []
    for (sw, ds) in runs:
        fits = {}
        for obs in OBSERVABLES:
            made = fit.fit_dataset(ds, fit.FitOptions(observable=obs))
            store.write_netcdf(made, folder / f"{sw.name}.{obs}.fits.nc")
            fits[obs] = fit.with_omitted(made)
            if "beta_inf" in fits[obs]:
                extrapolated += extrapolations(sw, fits[obs], obs)
        report.write_report(ds, fits[OBSERVABLES[0]], folder / sw.name, echo=print)
        rows += rows_of(sw, fits)
    figure(rows, extrapolated, folder / "beta_vs_H.png")
    head = ("| profile | H | N | members | 1/(1+H) | beta (width) | 95% CI | window (s) | "
            "verdict | beta (spacing) | 95% CI | window (s) | verdict |")
    lines = ["# Coarsening: extremal-plug growth against roughness (docs/model.md E9)", "",
             "Exact runs of rough channels (both plates rough, mu_d = 0.3, mu_s = 0.5); for "
             "each grid point the ensemble-mean width and spacing (N / count) of extremal "
             "plugs are fitted in log-log over a window found by `dvf fit`'s rule (Lepski's, "
             "from the data's bootstrap errors), with 95% BCa bootstrap intervals over "
             "members in which the window is chosen anew. `(not flat)`: no window longer "
             "than the shortest was accepted, the number is an effective slope. The verdict "
             "says whether the interval contains 1/(1+H) and, if not, why. `smooth` profiles "
             "have no single prediction (1/3 below the correlation length, white-noise-like "
             "beyond).", "",
             "![beta against H](beta_vs_H.png)", "", head, "|" + "---|" * 13]
    for r in rows:
        pred = 1 / (1 + r["H"]) if r["H"] is not None else np.nan
        cells = [r["kind"], g(r["H"]), str(r["N"]), str(r["members"]), g(pred)]
        for obs in OBSERVABLES:
            b, lo, hi, t0, t1, flat, why = r[obs]
            cells += [g(b), f"[{g(lo)}, {g(hi)}]",
                      f"{g(t0, 2)} - {g(t1, 2)}{'' if flat else ' (not flat)'}", why]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Extrapolated to infinite N", "",
              "`beta(N) = beta_inf + a N^-omega` over the layer counts (dvf fit's "
              "`beta_inf`, 95% parametric-bootstrap intervals):", "",
              "| profile | H | observable | 1/(1+H) | beta_inf | 95% CI | verdict |",
              "|---|---|---|---|---|---|---|"]
    for e in extrapolated:
        pred = 1 / (1 + e["H"]) if e["H"] is not None else np.nan
        lines.append(f"| {e['kind']} | {g(e['H'])} | {e['obs']} | {g(pred)} | "
                     f"{g(e['beta_inf'])} | [{g(e['lo'])}, {g(e['hi'])}] | {e['verdict']} |")
    lines += ["", "Per-sweep reports: [coarsening/report.md](coarsening/report.md), "
              "[coarsening_fbm/report.md](coarsening_fbm/report.md).", ""]
    path = folder / "report.md"
    path.write_text("\n".join(lines))
    print(path)


if __name__ == "__main__":
    main()
