"""Coarsening of rough channels: the extremal-plug growth exponent against roughness H.

    python scripts/coarsening_study.py [-o coarsening-report] [--workers 2] [--restart]

physics.md E9 predicts that extremal plugs (plugs at local velocity extrema)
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
from pathlib import Path

import numpy as np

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
        sel = dict(zip(sw.keys, point))
        scene = sw.scene(p)
        row = {"kind": scene.profile["kind"], "H": hurst_of(sw, p), "N": scene.layers,
               "members": sw.members}
        for obs, fits in fits_by_obs.items():
            f = fits.sel(sel)
            row[obs] = (f.beta.item(), f.beta_ci_low.item(), f.beta_ci_high.item(),
                        f.window_start.item(), f.window_end.item(), int(f.window_flat.item()))
        rows.append(row)
    return rows


def figure(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    hs = np.linspace(-0.6, 1.0, 100)
    ax.plot(hs, 1 / (1 + hs), "k:", label="1/(1+H) (physics.md E9)")
    sizes = sorted({r["N"] for r in rows})
    markers = dict(zip(sizes, "os^Dv"))
    for obs, color in zip(OBSERVABLES, ("C0", "C3")):
        for n in sizes:
            pts = [r for r in rows if r["N"] == n and r["H"] is not None
                   and np.isfinite(r[obs][0])]
            if not pts:
                continue
            h = np.array([r["H"] for r in pts]) + (0.01 if obs.endswith("spacing") else 0)
            b = np.array([r[obs][0] for r in pts])
            err = np.array([[r[obs][0] - r[obs][1], r[obs][2] - r[obs][0]] for r in pts]).T
            ax.errorbar(h, b, yerr=np.abs(err), fmt=markers[n], color=color, capsize=3,
                        alpha=0.5 + 0.5 * (n == sizes[-1]),
                        label=f"{obs.replace('extremal_plug_', '')}, N = {n}")
    ax.set_xlabel("roughness exponent H of the initial profile")
    ax.set_ylabel("growth exponent beta (95% interval)")
    ax.set_ylim(0, 2.6)
    ax.legend(fontsize=7)
    ax.set_title("extremal-plug growth against roughness")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="coarsening-report")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--restart", action="store_true",
                    help="discard parts left by a different version of a sweep file")
    args = ap.parse_args()
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    runs = [sweep_mod.run_file(SWEEPS / f"{name}.toml", folder / f"{name}.nc",
                               workers=args.workers, restart=args.restart,
                               history=f"scripts/coarsening_study.py ({name})")
            for name in ("coarsening", "coarsening_fbm")]
    rows = []
    for (sw, ds) in runs:
        fits = {}
        for obs in OBSERVABLES:
            fits[obs] = fit.fit_dataset(ds, fit.FitOptions(observable=obs))
            fits[obs].to_netcdf(folder / f"{sw.name}.{obs}.fits.nc")
        report.write_report(ds, fits[OBSERVABLES[0]], folder / sw.name, echo=print)
        rows += rows_of(sw, fits)
    figure(rows, folder / "beta_vs_H.png")
    head = ("| profile | H | N | members | 1/(1+H) | beta (width) | 95% CI | window (s) | "
            "beta (spacing) | 95% CI | window (s) |")
    lines = ["# Coarsening: extremal-plug growth against roughness (physics.md E9)", "",
             "Exact runs of rough channels (both plates rough, mu_d = 0.3, mu_s = 0.5); for "
             "each grid point the ensemble-mean width and spacing (N / count) of extremal "
             "plugs are fitted in log-log over a window of flat local slopes, with 95% BCa "
             "bootstrap intervals over members. `(not flat)`: no window with flat slopes "
             "was found, the number is an effective slope. `smooth` profiles have no single "
             "prediction (1/3 below the correlation length, white-noise-like beyond).", "",
             "![beta against H](beta_vs_H.png)", "", head, "|" + "---|" * 11]
    for r in rows:
        pred = 1 / (1 + r["H"]) if r["H"] is not None else np.nan
        cells = [r["kind"], g(r["H"]), str(r["N"]), str(r["members"]), g(pred)]
        for obs in OBSERVABLES:
            b, lo, hi, t0, t1, flat = r[obs]
            cells += [g(b), f"[{g(lo)}, {g(hi)}]",
                      f"{g(t0, 2)} - {g(t1, 2)}{'' if flat else ' (not flat)'}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Per-sweep reports: [coarsening/report.md](coarsening/report.md), "
              "[coarsening_fbm/report.md](coarsening_fbm/report.md).", ""]
    path = folder / "report.md"
    path.write_text("\n".join(lines))
    print(path)


if __name__ == "__main__":
    main()
