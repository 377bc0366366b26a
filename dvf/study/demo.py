"""The README's default job (``dvf demo``): a small built-in sweep, its fit and its report.

In about a minute on 2 cores (cluster start-up included) it runs:

1. an exact check: a graded-profile channel against the time to a single plug
   (docs/model.md E2, eq. 8 of the paper);
2. a sweep (``demo_sweep.toml``, written into the output folder) of white-noise
   and random-walk channels over three layer counts, on a local dask cluster:
   ``sweep.nc``;
3. its fit (``sweep.fits.nc``: extremal-plug growth exponents against E9's
   ``1/(1+H)``, convergence times, ``T`` against ``N``) and report
   (``report.md`` with PNG figures).

Rerunning it resumes the sweep from its parts.
"""

import shlex
import sys
from pathlib import Path

import numpy as np

from .. import store
from ..scene import Scene
from ..solvers import event
from . import fit, report
from . import sweep as sweep_mod

SWEEP = """\
# dvf demo: coarsening of rough channels (docs/model.md E9), written by `dvf demo`
[sweep]
name = "demo"
members = {members}
seed = 2026

[base]
layers = {layers}
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "white"
mean = 5.0
amplitude = 1.0
[base.run]
t_end = 100.0
samples = 41
spacing = "log"
t_first = 1e-5

[grid]
"profile.kind" = ["white", "random_walk"]
layers = {grid}
"""

GRADED = {
    "layers": 50, "width": 1e-2, "density": 1500.0, "pressure": 100.0,
    "mu_d": 0.3, "mu_s": 0.5,
    "profile": {"kind": "graded", "mean": 5.0, "amplitude": 2.0, "random": True, "seed": 7},
    "run": {"t_end": 100.0, "samples": 2},
}


#: what the demo writes into its folder (with the report's files)
DEMO_FILES = ("demo_sweep.toml", "sweep.nc", "sweep.fits.nc", "sweep.nc.parts",
              "sweep.nc.lock") + report.REPORT_FILES


def prepare(output, overwrite=False):
    """Check the output folder before any work: the demo replaces only what an earlier
    demo wrote there (its ``demo_sweep.toml`` says so), unless ``overwrite``."""
    from ..outputs import claim_folder, first_line_is

    folder = Path(output)
    first_line = SWEEP.splitlines()[0]
    return claim_folder(folder, DEMO_FILES,
                        lambda path: first_line_is(folder / "demo_sweep.toml", first_line),
                        overwrite=overwrite)


def _graded_check(echo):
    graded = Scene.from_dict(GRADED)
    v0 = graded.initial_velocities(1)
    res = event.solve(graded, v0, events=False, velocity=False)
    rho_d = graded.mass[0]
    T_exact = rho_d / (2 * graded.mu_d[1] * graded.pressure[1]) * np.sum(v0[0] - v0[0].min())
    T = float(res.convergence_time[0])
    echo(f"graded profile, {graded.layers} layers: T = {T:.12g} s, eq. (8) gives "
         f"{T_exact:.12g} s (relative difference {abs(T / T_exact - 1):.1e})")
    return "\n".join([
        "## Exact check first: a graded profile (docs/model.md E2)", "",
        f"{graded.layers} layers with random increasing velocities; the time to a single plug "
        "is `T = rho d / (2 mu_d P) * sum_m (v0_m - v0_1)` (the paper's eq. 8, which is right; "
        "its eq. 7 for the waiting times has the sign of the velocity difference wrong).", "",
        "| quantity | value |", "|---|---|",
        f"| T, exact solver (s) | {T:.12g} |", f"| T, eq. (8) (s) | {T_exact:.12g} |",
        f"| relative difference | {abs(T / T_exact - 1):.1e} |"])


def layer_grid(layers):
    """Three layer counts up to ``layers`` (fewer if they coincide)."""
    return sorted({max(10, layers // 10), max(10, layers // 3), layers})


def run(folder, members=100, layers=3000, history=None, echo=print, workers=2,
        progress=None, note=None):
    """Run the demo into ``folder``; return the path of the report."""
    history = history or store.history_line("dvf demo from " + shlex.join(sys.argv))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    intro = _graded_check(echo)

    path = folder / "demo_sweep.toml"
    path.write_text(SWEEP.format(members=members, layers=layers, grid=layer_grid(layers)))
    out = folder / "sweep.nc"
    echo(f"sweep: {members} members at each point of {path.name}, on a local dask cluster of "
         f"{workers} worker(s)")
    _, ds = sweep_mod.run_file(path, out, workers=workers, restart=True, keep_parts=False,
                               history=history, progress=progress, note=note)
    fits = fit.fit_dataset(ds, history="dvf demo: fit")
    store.write_netcdf(fits, folder / "sweep.fits.nc")
    echo(report.tables.format_table(fits))
    return report.write_report(ds, fits, folder, title="dvf demo report", echo=echo,
                               intro=intro + "\n\nData: `sweep.nc` (the sweep), "
                               "`sweep.fits.nc` (the fits); open with `xarray.open_dataset`.")
