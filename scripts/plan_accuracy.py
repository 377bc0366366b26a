"""How good is the plan's run-time estimate? The plan beside the measured run, per sweep.

    python scripts/plan_accuracy.py [--quick] [--workers 2] [--keep FOLDER]

For each sweep below, `dvf sweep` runs end to end in a fresh process, as a user
would run it. Its one-line plan (printed before any work) gives the time the whole
command takes ("about T in all": the time so far, that is dvf's start and the plan's
calibration, then the workers' start and stop, the compute over them and the
output's write); the clock gives the elapsed time of the whole command. Printed per
sweep:

- est/events: the work the plan's cost model expects over the work the members
  did (events, or the stepping solvers' layer-steps);
- printed s, elapsed s and printed/elapsed: the aim is within a factor of 1.5.

The sweeps: the README's demo; the repository's graded and parabola sweeps; many
one-member tasks of 50 layers (scheduling-bound); few members at 2 x 10^5
layers (the calibration runs at 2 x 10^4 and extrapolates); a tilted channel,
whose plugs split (more events than layers, so the estimate is low); a stepping
sweep and the repository's mu(I) incline sweep (steps, not events).
"""

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import xarray as xr

REPO = Path(__file__).resolve().parents[1]

TINY = """\
[sweep]
name = "tiny_tasks"
members = {members}
seed = 5
members_per_task = 1
[base]
layers = 50
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "white"
mean = 5.0
[base.run]
t_end = 1000.0
samples = 11
spacing = "log"
t_first = 1e-4
"""

BIG = """\
[sweep]
name = "big_layers"
members = {members}
seed = 6
members_per_task = 1
[base]
layers = 200000
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "white"
mean = 5.0
[base.run]
t_end = 10000.0
samples = 41
spacing = "log"
t_first = 1e-6
[grid]
"profile.kind" = ["white", "random_walk"]
"""

TILTED = """\
[sweep]
name = "tilted"
members = {members}
seed = 7
[base]
layers = 400
width = 0.01
density = 1500.0
pressure = 2000.0
mu_d = 0.25
mu_s = 0.4
plate_a = "smooth"
plate_b = "rough"
tilt = 30.0
[base.profile]
kind = "white"
mean = 1.0
[base.run]
t_end = 1.0
samples = 21
[grid]
tilt = [10.0, 30.0, 50.0]
"""

STEPPING = """\
[sweep]
name = "stepping"
members = {members}
seed = 3
[base]
layers = 2000
width = 0.001
density = 1.0
pressure = 1.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "white"
mean = 1.0
[base.run]
solver = "stepping"
dt = 1e-3
t_end = 1.0
samples = 11
[grid]
layers = [1000, 4000, 16000]
"""


def cases(quick):
    from dvf.study import demo

    m = 1 if quick else 4
    graded = (REPO / "sweeps" / "paper_graded.toml").read_text()
    if quick:
        graded = graded.replace("members = 100", "members = 20")
    return [
        ("demo", demo.SWEEP.format(members=20 if quick else 100, layers=3000,
                                   grid=demo.layer_grid(3000))),
        ("paper_graded", graded),
        ("paper_parabola", (REPO / "sweeps" / "paper_parabola.toml").read_text()),
        ("tiny_tasks", TINY.format(members=200 if quick else 1000)),
        ("big_layers", BIG.format(members=1 if quick else 40)),
        ("tilted", TILTED.format(members=5 * m)),
        ("stepping", STEPPING.format(members=4 * m)),
        ("incline_mu_of_i", (REPO / "sweeps" / "incline_mu_of_i.toml").read_text().replace(
            "members = 4", f"members = {m}")),
    ]


def measure(name, text, folder, workers):
    """The plan of sweep ``text`` (made here), then `dvf sweep` on it in a fresh process."""
    from dvf.study import sweep as sweep_mod
    from dvf.study.plan import plan

    src = folder / f"{name}.toml"
    src.write_text(text)
    out = folder / f"{name}.nc"
    pl = plan(sweep_mod.load_sweep(src), workers=workers)  # the cost model's work
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "dvf.cli", "sweep", str(src), "-o", str(out),
                          "--workers", str(workers)], capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"{name}: dvf sweep failed:\n{res.stderr}")
    found = re.search(r"about ([0-9.e+]+) (s|min|h) in all", res.stderr)
    if found is None:
        raise SystemExit(f"{name}: no plan line in dvf sweep's output:\n{res.stderr}")
    printed = float(found[1]) * {"s": 1, "min": 60, "h": 3600}[found[2]]
    with xr.open_dataset(out) as ds:
        events = float(ds["event_count"].sum())
        n = int(ds["event_count"].size)
        per_point = [json.loads(str(t))["layers"] for t in ds["scene"].values.ravel()]
        est_events = pl["events_per_layer"] * float(sum(per_point)) * ds.sizes["member"]
    return dict(members=n, est_events=est_events, events=events, plan=pl,
                printed=printed, elapsed=elapsed)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sweeps (a few minutes)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", type=Path, default=None, help="folder to keep the outputs in")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        r = measure("fixed", TINY.format(members=1), folder, args.workers)
        fixed = r["elapsed"] - r["printed"] + r["plan"]["start_seconds"]
        print(f"the workers' start and stop (a sweep of one member of 50 layers, end to end, "
              f"less the rest of its printed plan): {fixed:.3g} s; the plan assumes "
              f"{r['plan']['start_seconds']:.3g} s (dvf.study.plan.START_SECONDS)")
        print(f"{'sweep':16s} {'members':>8s} {'events':>9s} {'est/events':>10s} "
              f"{'printed s':>9s} {'elapsed s':>9s} {'printed/elapsed':>15s}")
        for name, text in cases(args.quick):
            r = measure(name, text, folder, args.workers)
            print(f"{name:16s} {r['members']:8d} {r['events']:9.3g} "
                  f"{r['est_events'] / r['events']:10.2f} {r['printed']:9.3g} "
                  f"{r['elapsed']:9.3g} {r['printed'] / r['elapsed']:15.2f}", flush=True)


if __name__ == "__main__":
    main()
