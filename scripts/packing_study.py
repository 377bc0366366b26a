"""Friction that follows the packing: shear bands, plug growth against K, and the mu(I)
incline beside its steady state.

    python scripts/packing_study.py [-o packing-report] [--workers 2] [--quick]

Writes ``report.md`` and three figures to the output folder (docs/model.md, "Friction
that follows the packing", gives the model and its exact results):

1. **Shear bands.** A glass-bead mu(I) incline at 25 degrees (Jop et al. 2006, free
   surface, rough base), from rest, with a dense uniform packing (phi_0 above phi_c =
   0.6, a = 0). The band is measured by the effective number of slipping interfaces,
   ``(sum |s_j|)^2 / sum s_j^2`` over the slips ``s_j`` (1 where one interface carries
   all the shear, N where all carry the same), against time: for K, for phi_0 - phi_c
   and for N (``bands.png``), and the slip profile of one dense run at several times
   (``band_profiles.png``).
2. **Plug growth against K.** ``sweeps/packing_coarsening.toml`` (white noise and random
   walk, K = 0, 2, 8, stepping solver) run with ``dvf sweep``'s machinery and fitted
   with ``dvf fit``'s: beta with its 95% interval and the verdict against the K = 0
   prediction of E9 (``growth.png``: beta against K).
3. **The mu(I) incline against E10**: the surface velocity without packing, at the
   flow's critical packing phi_eq(I_theta) and from rest at phi_c, beside E10.

``--quick`` runs smaller cases (about 20 s on 2 cores; the full study about four
minutes).
A measurement: whatever the numbers are, they are reported. Built on dvf's public API.
"""

import argparse
import math
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import dvf  # noqa: E402
from dvf.solvers import stepping  # noqa: E402
from dvf.study import fit, theory  # noqa: E402
from dvf.study import sweep as sweep_mod  # noqa: E402

SWEEPS = Path(__file__).resolve().parent.parent / "sweeps"
MU_S, MU_2, I_0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279
PHI_C = 0.6


def incline(n, packing=None, profile=None, t_end=20.0, dt=1e-3, samples=41):
    """The glass-bead incline at 25 degrees, ``packing`` its [packing] (None: none)."""
    table = {"layers": n, "width": 1e-3, "density": 1500.0, "pressure": 0.0, "mu_s": MU_S,
             "tilt": 65.0, "plate_a": "smooth", "plate_b": "rough",
             "friction": {"law": "mu_of_i", "mu_2": MU_2, "i_0": I_0},
             "profile": profile or {"kind": "values", "values": [0.0] * n},
             "run": {"t_end": t_end, "samples": samples, "spacing": "log", "t_first": 1e-2,
                     "dt": dt}}
    if packing is not None:
        table["packing"] = packing
    return dvf.Scene.from_dict(table)


def slips(v):
    """|v_i - v_(i+1)| at interfaces 1..N (the last against the rough base)."""
    return np.abs(np.diff(np.concatenate([v, np.zeros(v.shape[:-1] + (1,))], axis=-1),
                          axis=-1))


def band_width(v):
    """The effective number of slipping interfaces at each output time (0 at rest)."""
    s = slips(v)
    total = s.sum(-1)
    return np.where(total > 0, total ** 2 / np.maximum((s ** 2).sum(-1), 1e-300), 0.0)


def run_band(n, k, excess, t_end):
    """Times, velocities and band widths of the dense incline (K = ``k``, phi_0 = phi_c
    + ``excess``; ``k = None``: no packing), or the reason it could not run."""
    packing = None if k is None else {"phi_0": PHI_C + excess, "phi_c": PHI_C,
                                      "dilatancy": k}
    sc = incline(n, packing, t_end=t_end)
    try:
        res = stepping.solve(sc, sc.initial_velocities(1))
    except dvf.RunError as err:
        return sc.times, None, None, str(err)
    v = res.velocity[0]
    return sc.times, v, band_width(v), ""


def bands(out, quick):
    """Part 1: the band against K, phi_0 - phi_c and N. Returns report lines."""
    t_end = 5.0 if quick else 20.0
    cases = {
        "K (phi_0 - phi_c = 0.02, N = 40)": [(40, k, 0.02, f"K = {k:g}") for k in
                                              (0.0, 1.0, 2.0, 4.0)],
        "phi_0 - phi_c (K = 2, N = 40)": [(40, 2.0, e, f"phi_0 - phi_c = {e:g}") for e in
                                           (0.0, 0.01, 0.02, 0.03)],
        "N (K = 4, phi_0 - phi_c = 0.02)": [(n, 4.0, 0.02, f"N = {n}") for n in
                                             ((20, 40) if quick else (20, 40, 80))],
    }
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    lines = ["## 1. Shear bands on a dense mu(I) incline", "",
             "Glass beads at 25 degrees from rest, a = 0 (phi_eq = phi_c = 0.6); the band is "
             "the effective number of slipping interfaces over N (1/N: one interface "
             "carries the shear).", "",
             "| case | narrowest band (interfaces) | at t (s) | band at t_end | v_surface "
             "at t_end (m/s) |", "|---|---|---|---|---|"]
    done = {}
    for ax, (title, runs) in zip(axes, cases.items()):
        for n, k, excess, label in runs:
            if (n, k, excess) not in done:
                done[n, k, excess] = run_band(n, k, excess, t_end)
                t, v, w, why = done[n, k, excess]
                case = f"K = {k:g}, phi_0 - phi_c = {excess:g}, N = {n}"
                if v is None:
                    lines.append(f"| {case} | stopped: {why} | | | |")
                else:
                    moving = (w > 0) & (t > 0.02)
                    low = int(np.argmin(np.where(moving, w, np.inf)))
                    lines.append(f"| {case} | {w[low]:.2f} | {t[low]:.3g} | {w[-1]:.1f} | "
                                 f"{v[-1, 0]:.3g} |")
            t, v, w, _ = done[n, k, excess]
            if v is not None:
                ax.semilogx(t[w > 0], w[w > 0] / n, marker="o", ms=3, label=label)
        ax.set_title(f"against {title}", fontsize=10)
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("slipping interfaces / N")
    fig.tight_layout()
    fig.savefig(out / "bands.png", dpi=110)
    plt.close(fig)
    t, v, _, _ = done[40, 4.0, 0.02]
    if v is not None:
        fig, ax = plt.subplots(figsize=(6, 4.5))
        depth = np.arange(1, v.shape[1] + 1)
        shown = np.unique(np.linspace(4, t.size - 1, 6).astype(int))
        shapes = [slips(v[i]) / max(slips(v[i]).max(), 1e-300) for i in shown]
        for at, (i, shape) in enumerate(zip(shown, shapes)):
            hidden = at + 1 < len(shapes) and np.allclose(shape, shapes[at + 1], atol=1e-3)
            ax.plot(shape, depth, marker="o", ms=3, label=f"t = {t[i]:.2g} s"
                    + (" (under the next: the same)" if hidden else ""))
        ax.invert_yaxis()
        ax.set_xlabel("slip |v_j - v_(j+1)| / its largest")
        ax.set_ylabel("interface (depth, 40 = the rough base)")
        ax.set_title("K = 4, phi_0 - phi_c = 0.02: the band at the base, then widening",
                     fontsize=10)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "band_profiles.png", dpi=110)
        plt.close(fig)
    lines += ["", "![bands](bands.png)", "", "![band profiles](band_profiles.png)", ""]
    return lines


def growth(out, workers, quick):
    """Part 2: beta against K from sweeps/packing_coarsening.toml. Returns report lines."""
    text = (SWEEPS / "packing_coarsening.toml").read_text()
    if quick:
        text = (text.replace("members = 20", "members = 4")
                .replace("layers = 2000", "layers = 500"))
    folder = Path(tempfile.mkdtemp(dir=out))
    path = folder / "packing_coarsening.toml"
    path.write_text(text)
    _, ds = sweep_mod.run_file(path, out / "packing_coarsening.nc", workers=workers,
                               keep_parts=False)
    fits = fit.fit_dataset(ds)
    path.unlink()
    folder.rmdir()
    lines = ["## 2. Plug growth against K", "",
             "`sweeps/packing_coarsening.toml`" + (" (--quick: 4 members, N = 500)" if quick
                                                   else "") +
             ": the extremal-plug width's exponent with its 95% interval, against E9's "
             "prediction for uniform friction (K = 0).", "",
             "| profile | K | beta | 95% CI | predicted (K = 0) | verdict |",
             "|---|---|---|---|---|---|"]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for kind, marker in (("white", "o"), ("random_walk", "s")):
        ks, betas, err = [], [], []
        for k in fits["packing_dilatancy"].values:
            f = fits.sel(packing_dilatancy=k, profile_kind=kind)
            beta, lo, hi = (f[name].item() for name in ("beta", "beta_ci_low", "beta_ci_high"))
            verdict = f["beta_verdict"].item() or ("agrees" if f["beta_consistent"].item() == 1
                                                   else "-")
            lines.append(f"| {kind} | {k:g} | {beta:.4g} | [{lo:.4g}, {hi:.4g}] | "
                         f"{f['beta_predicted'].item():.4g} | {verdict} |")
            if np.isfinite(beta):
                ks.append(k)
                betas.append(beta)
                err.append([beta - lo, hi - beta])
        if ks:
            ax.errorbar(ks, betas, yerr=np.array(err).T, marker=marker, capsize=3, ls="none",
                        label=f"{kind}: measured, 95% CI")
        pred = float(fits.sel(profile_kind=kind)["beta_predicted"].values.ravel()[0])
        ax.axhline(pred, ls=":", color="grey")
        ax.text(fits["packing_dilatancy"].values.max(), pred, f" E9, K = 0: {pred:.3g}",
                va="bottom", ha="right", fontsize=8)
    ax.set_xlabel("dilatancy K")
    ax.set_ylabel("growth exponent beta")
    ax.set_title("extremal-plug growth from a dense start (phi_0 - phi_c = 0.02)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "growth.png", dpi=110)
    plt.close(fig)
    notes = sorted({str(x) for x in np.ravel(fits["prediction_note"].values) if x}) \
        if "prediction_note" in fits else []
    lines += [""] + [f"- {note}" for note in notes] + ["", "![growth](growth.png)", ""]
    return lines


def sanity():
    """Part 3: the mu(I) incline without packing and with it, beside E10."""
    n = 30
    base = incline(n, None)
    i_theta, bagnold = theory.bagnold(base)
    a = 0.5
    phi_eq = PHI_C - a * i_theta
    moving = {"kind": "values", "values": bagnold.tolist()}
    cases = [("no packing, from rest", None, None),
             (f"K = 1, a = {a}, phi_0 = phi_eq(I_theta) = {phi_eq:.4f}, from E10",
              {"phi_0": phi_eq, "phi_c": PHI_C, "dilatancy": 1.0, "a": a}, moving),
             (f"K = 1, a = {a}, phi_0 = phi_c, from rest",
              {"phi_0": PHI_C, "phi_c": PHI_C, "dilatancy": 1.0, "a": a}, None)]
    lines = ["## 3. The mu(I) incline beside E10", "",
             f"N = {n}, glass beads at 25 degrees, 80 s at dt = 0.01 s; E10's surface velocity "
             f"{bagnold[0]:.6g} m/s (I_theta = {i_theta:.5g}).", "",
             "| case | v_surface at 80 s (m/s) | relative to E10 | phi at the base |",
             "|---|---|---|---|"]
    for label, packing, profile in cases:
        sc = incline(n, packing, profile, t_end=80.0, dt=1e-2, samples=9)
        res = stepping.solve(sc, sc.initial_velocities(1))
        v = res.velocity[0, -1, 0]
        phi = "-" if res.packing is None else f"{res.packing[0, -1, n]:.6g}"
        lines.append(f"| {label} | {v:.6g} | {abs(v - bagnold[0]) / bagnold[0]:.1e} | {phi} |")
    return lines + [""]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="packing-report", help="output folder")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="smaller cases")
    args = ap.parse_args()
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# Friction that follows the packing", "",
             f"Made by `python scripts/packing_study.py{' --quick' if args.quick else ''}` "
             f"with dvf {dvf.__version__}; the model: docs/model.md, \"Friction that follows "
             "the packing\".", ""]
    lines += bands(out, args.quick)
    lines += growth(out, args.workers, args.quick)
    lines += sanity()
    (out / "report.md").write_text("\n".join(lines))
    print(out / "report.md")


if __name__ == "__main__":
    main()
