"""The README's default job (``dvf demo``): a small built-in ensemble and its report.

It runs, in well under a minute on one core:

1. a graded-profile channel, checked against the exact time to a single plug
   (physics.md E2, eq. 8 of the paper);
2. an ensemble of white-noise channels, with the cluster and extremal-plug
   observables on log-spaced times, stored as one netCDF dataset
   (``ensemble.nc``, dimension ``member``);
3. a Markdown report (``report.md``) with a PNG of the coarsening curves.

Until ``dvf sweep`` / ``dvf fit`` / ``dvf report`` exist, this is the main job.
"""

import shlex
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__, store
from .errors import InputError
from .scene import Scene
from .solvers import event

ENSEMBLE = {
    "layers": 1000, "width": 1e-3, "density": 1500.0, "pressure": 100.0,
    "mu_d": 0.3, "mu_s": 0.5,
    "profile": {"kind": "white", "mean": 5.0, "amplitude": 1.0, "seed": 2026},
    "run": {"t_end": 100.0, "samples": 41, "spacing": "log", "t_first": 1e-4},
}

GRADED = {
    "layers": 50, "width": 1e-2, "density": 1500.0, "pressure": 100.0,
    "mu_d": 0.3, "mu_s": 0.5,
    "profile": {"kind": "graded", "mean": 5.0, "amplitude": 2.0, "random": True, "seed": 7},
    "run": {"t_end": 100.0, "samples": 2},
}


def prepare(output):
    """Check the output folder can be made, before any work."""
    folder = Path(output)
    if folder.exists() and not folder.is_dir():
        raise InputError("-o", f"{folder} exists and is not a folder")
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("-o", f"folder {parent} does not exist")
    return folder


def _figure(ds, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = ds.time.values
    keep = t > 0
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    panels = (("cluster_count", "clusters", axes[0]),
              ("extremal_plug_width", "mean extremal plug width (layers)", axes[1]))
    for name, label, ax in panels:
        values = ds[name].values[:, keep].astype(float)
        mean = np.nanmean(values, axis=0)
        lo, hi = np.nanpercentile(values, [10, 90], axis=0)
        ax.fill_between(t[keep], lo, hi, alpha=0.3, label="10-90% of members")
        ax.loglog(t[keep], mean, label="ensemble mean")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label)
        ax.set_title(name)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(folder, members=200, layers=1000, history=None, echo=print):
    """Run the demo into ``folder``; return the path of the report."""
    history = history or "dvf demo from " + shlex.join(sys.argv)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    graded = Scene.from_dict(GRADED)
    v0 = graded.initial_velocities(1)
    res = event.solve(graded, v0, events=False, velocity=False)
    rho_d = graded.mass[0]
    T_exact = rho_d / (2 * graded.mu_d[1] * graded.pressure[1]) * np.sum(v0[0] - v0[0].min())
    T = float(res.convergence_time[0])
    echo(f"graded profile, {graded.layers} layers: T = {T:.12g} s, eq. (8) gives "
         f"{T_exact:.12g} s (relative difference {abs(T / T_exact - 1):.1e})")

    spec = dict(ENSEMBLE, layers=layers)
    scene = Scene.from_dict(spec)
    seed = scene.profile["seed"]
    v0 = scene.initial_velocities(members)
    t0 = time.perf_counter()
    res = event.solve(scene, v0, velocity=False, events=False)
    wall = time.perf_counter() - t0
    n_events = int(res.event_count.sum())
    echo(f"ensemble: {members} members x {layers} layers, {n_events} events in {wall:.2f} s")
    ds = store.ensemble_dataset(res, np.arange(members), attrs={
        "title": "dvf demo ensemble", "Conventions": store.CONVENTIONS, "source": store.SOURCE,
        "history": history, "dvf_version": __version__, "solver": scene.solver,
        "seed": int(seed), "scene": scene.to_json(), "scene_sha256": scene.digest()})
    store.write_netcdf(ds, folder / "ensemble.nc")
    _figure(ds, folder / "coarsening.png")

    ct = ds.convergence_time.values
    done = np.isfinite(ct)
    lines = [
        "# dvf demo report", "",
        f"dvf {__version__}; command: `{history}`", "",
        "## 1. Exact check: graded profile (physics.md E2)", "",
        f"{graded.layers} layers with random increasing velocities; the time to a single plug "
        "is `T = rho d / (2 mu_d P) * sum_m (v0_m - v0_1)` (the paper's eq. 8, which is right; "
        "its eq. 7 for the waiting times has the sign of the velocity difference wrong).", "",
        "| quantity | value |", "|---|---|",
        f"| T, exact solver (s) | {T:.12g} |", f"| T, eq. (8) (s) | {T_exact:.12g} |",
        f"| relative difference | {abs(T / T_exact - 1):.1e} |", "",
        "## 2. Coarsening of a white-noise channel", "",
        f"{members} members, {layers} layers between rough plates, velocities "
        f"`5 + N(0, 1)` m/s, mu_d = 0.3, mu_s = 0.5, P = 100 Pa, rho = 1500 kg/m3, "
        f"d = 1 mm; master seed {seed} (member k uses SeedSequence child k).", "",
        "![coarsening](coarsening.png)", "",
        "| quantity | value |", "|---|---|",
        f"| events | {n_events} |",
        f"| solver wall time (s) | {wall:.3f} |",
        f"| members converged to one plug by t_end = {scene.t_end} s | {done.sum()} / "
        f"{members} |",
    ]
    if done.any():
        lines.append(f"| median convergence time (s) | {np.median(ct[done]):.4g} |")
    lines += ["", "Data: `ensemble.nc` (netCDF, CF-1.10; open with `xarray.open_dataset`).", ""]
    report = folder / "report.md"
    report.write_text("\n".join(lines))
    return report
