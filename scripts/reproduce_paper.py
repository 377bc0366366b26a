"""Reproduce the paper's numbers with dvf and set ours beside them.

    python scripts/reproduce_paper.py [-o paper-report] [--workers 2] [--restart]

Runs the paper's sweeps in ``sweeps/`` (graded profiles, eq. 8; the plug at a
quadratic maximum, eq. 15; the incline, eq. 9) on a local dask cluster, fits
them with :mod:`dvf.study.fit`, writes a report per sweep (:mod:`dvf.study.report`) and one
``report.md`` that puts every number of the paper beside ours, including where
the paper is wrong (docs/model.md, "Where dvf differs from the paper", has the corrections). Built only on
dvf's public API: ``dvf.study.sweep``, ``dvf.study.fit``, ``dvf.study.report``. A rerun resumes
the sweeps from their parts.
"""

import argparse
from pathlib import Path

import numpy as np

from dvf.study import fit, report
from dvf.study import sweep as sweep_mod

SWEEPS = Path(__file__).resolve().parent.parent / "sweeps"


def g(x, digits=4):
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def graded_section(sw, ds, folder):
    fits = fit.with_omitted(fit.fit_dataset(ds, fit.FitOptions(observable="max_plug_width")))
    report.write_report(ds, fits, folder / "graded", echo=print)
    rows = ["| N | median T, dvf (s) | 95% CI | median T, eq. (8) (s) | "
            "max relative difference over members |", "|---|---|---|---|---|"]
    for n in fits["layers"].values:
        f = fits.sel(layers=n)
        rows.append(f"| {n} | {g(f.convergence_time_median.item(), 8)} | "
                    f"[{g(f.convergence_time_ci_low.item())}, {g(f.convergence_time_ci_high.item())}]"
                    f" | {g(f.convergence_time_predicted.item(), 8)} | "
                    f"{g(f.convergence_time_max_rel_error.item(), 2)} |")
    a = fits.convergence_exponent.item()
    return [
        "## Graded profiles: time to a single plug (paper eq. 7 and 8; docs/model.md E2)", "",
        f"{sw.members} random graded profiles at each N. The paper's eq. (8), "
        "`T = rho d/(2 mu_d P) sum_m (v0_m - v0_1)`, is right: dvf's exact times equal it "
        "member by member to rounding. Its eq. (7) for the waiting time of layer `N-m` "
        "prints `v0_{N-m} - v0_{N-m+1}` (negative); the right difference is "
        "`v0_{N-m+1} - v0_{N-m}`.", ""] + rows + [
        "", f"Median T against N: exponent {g(a)} "
        f"[{g(fits.convergence_exponent_ci_low.item())}, "
        f"{g(fits.convergence_exponent_ci_high.item())}] (the paper gives no exponent; the "
        "sum has N terms of order one, so T grows like N).", "",
        "Details: [graded/report.md](graded/report.md).", ""]


def parabola_section(sw, ds, folder):
    fits = fit.with_omitted(fit.fit_dataset(ds))
    report.write_report(ds, fits, folder / "parabola", echo=print)
    rows = ["| mu_d | C (s^-1 m^-1) | beta, dvf | 95% CI | paper | w^3/t, dvf (m^3/s) | 95% CI | "
            "12 lambda/C | paper 2 lambda/(3C) | dvf / paper |", "|---|---|---|---|---|---|---|---|---|---|"]
    inside = 0
    for mu in fits["mu_d"].values:
        for c in fits["profile_curvature"].values:
            f = fits.sel(mu_d=mu, profile_curvature=c)
            k, lo, hi = (f.prefactor.item(), f.prefactor_ci_low.item(),
                         f.prefactor_ci_high.item())
            pred, paper = f.prefactor_predicted.item(), f.prefactor_paper.item()
            inside += lo <= pred <= hi
            rows.append(f"| {mu} | {c} | {g(f.beta.item())} | [{g(f.beta_ci_low.item())}, "
                        f"{g(f.beta_ci_high.item())}] | 1/3 | {g(k)} | [{g(lo)}, {g(hi)}] | "
                        f"{g(pred)} | {g(paper)} | {g(k / paper, 3)} |")
    return [
        "## Plug at a quadratic maximum (paper eq. 15; docs/model.md E4)", "",
        "One deterministic parabola `v = u0 - C x^2` per grid point, 4000 layers. The paper's "
        "exponent 1/3 is right. Its prefactor is not: it gives `w = (2 lambda t/(3C))^(1/3)`, "
        "dvf measures `w^3/t = 12 lambda/C` (lambda = mu_d P/rho), 18 times the paper's value "
        f"(2.62 times in `w`). The interval of `w^3/t` contains `12 lambda/C` at {inside} of "
        f"{fits.beta.size} points.", ""] + rows + [
        "", "Details: [parabola/report.md](parabola/report.md).", ""]


def incline_section(sw, ds, folder):
    fits = fit.with_omitted(fit.fit_dataset(ds))
    t = ds["t"].values
    first = t[np.nonzero(t > 0)[0][0]]
    rows = ["| tilt (deg) | onset rule | k* | n, docs/model.md E8 | paper: n >= k* | "
            f"rest holds (E8) | top plug at t = {g(first, 3)} s (dvf) | layers moving |",
            "|---|---|---|---|---|---|---|---|"]
    for tilt, onset in sw.points():
        sel = {"tilt": tilt, "onset": onset}
        f = fits.sel(sel)
        v = ds.velocity.sel(sel).isel(member=0).sel(t=first).values
        pred = int(f.onset_layers_predicted.item())
        note = " (holds)" if pred == 0 else (" (rigid plug)" if onset == "ratio" else "")
        paper = int(f.onset_layers_paper.item())
        rows.append(f"| {tilt} | {onset} | {g(f.critical_depth.item())} | {pred}{note} | "
                    f"{paper if pred else '-'} | "
                    f"{'yes' if f.onset_rest_holds.item() == 1 else 'no'} | "
                    f"{int(f.onset_layers.item())} | "
                    f"{int(np.count_nonzero(v))} |")
    return [
        "## Incline from rest (paper eq. 9; docs/model.md E8)", "",
        "Plate A smooth on top, plate B rough below, 40 layers at rest. Interface k is "
        "overloaded iff `k > k* = mu_s P/(rho g d (cos a - mu_s sin a))`. With the "
        "`shallowest` onset rule the top `floor(k*) + 1` layers go first (the paper's "
        "eq. 9 writes `n >= k*`, which differs at integer `k*`, where the interface holds); "
        "with the `ratio` rule the whole stack slides on plate B as one rigid plug. Where the "
        "stack below the first plug cannot hold (docs/model.md E8: `(k-n) m g cos a + mu_d P_n > "
        "mu_s P_k` for some deeper k) it breaks too, and the parts that would then run into "
        "the first plug move with it, so the top cluster is larger than n.", ""] + rows + [""]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="paper-report")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--restart", action="store_true",
                    help="discard parts left by a different version of a sweep file")
    args = ap.parse_args()
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    graded, parabola, incline = (
        sweep_mod.run_file(SWEEPS / f"{name}.toml", folder / f"{name}.nc", workers=args.workers,
                           restart=args.restart, history=f"scripts/reproduce_paper.py ({name})")
        for name in ("paper_graded", "paper_parabola", "paper_incline"))
    lines = ["# The paper's numbers, reproduced with dvf", "",
             "Every number below comes from the exact event-driven solver on the sweeps in "
             "`sweeps/`; intervals are 95% (bootstrap over members where there are several, "
             "the least-squares interval otherwise). Where the paper and dvf differ, "
             "docs/model.md (\"Where dvf differs from the paper\") was checked.", ""]
    lines += graded_section(*graded, folder)
    lines += parabola_section(*parabola, folder)
    lines += incline_section(*incline, folder)
    path = folder / "report.md"
    path.write_text("\n".join(lines))
    print(path)


if __name__ == "__main__":
    main()
