"""Coverage of beta's interval, and what the verdicts say, on real ensembles.

    python scripts/interval_coverage.py [-o coverage] [--members 50] [--ensembles 40]
        [--layers 1000 3000 10000] [--resamples 2000] [--workers 2]

Runs one sweep of channels from white-noise, random-walk and fBm (H = 0.2, 0.5,
0.8) starts over ``--layers`` with ``ensembles * members`` members, splits each
grid point's members into ``--ensembles`` independent ensembles of ``--members``
(the ensembles of a user's sweep: the members of one point are independent), and
fits each ensemble as ``dvf fit`` does. Per point it prints:

- the mean and seed-to-seed spread (standard deviation) of beta over the ensembles,
  beside the prediction 1/(1+H) (docs/model.md E9);
- coverage: the fraction of ensembles whose interval contains the mean beta of the
  others (what the interval estimates is the expected fit at that N, which a
  finite-size crossover keeps off the prediction);
- the width ratio: the mean interval width over the width the seed-to-seed spread
  implies (2 z sd), 1 for an interval as wide as the spread;
- how often the interval excludes the prediction, and the verdicts given then.

The whole takes about 5 minutes on 2 cores with the defaults. A measurement:
whatever the numbers are, they are printed. Built only on dvf's public API.
"""

import argparse
import collections
import re
from pathlib import Path

import numpy as np
from scipy import stats

from dvf.study import fit, theory
from dvf.study import sweep as sweep_mod
from dvf.study.dataset import grid_of

SWEEP = """
[sweep]
name = "interval_coverage_{name}"
members = {members}
seed = {seed}

[base]
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
layers = 1000
[base.profile]
kind = "{kind}"
mean = 5.0
amplitude = 1.0
[base.run]
t_end = 10000.0
samples = 81
spacing = "log"
t_first = 1e-6

[grid]
layers = {layers}
{grid}

[output]
observables = ["extremal_plug_width"]
"""

#: the two sweeps: name -> (seed, base kind, the profile's grid line)
SWEEPS = {"white_rw": (21, "white", '"profile.kind" = ["white", "random_walk"]'),
          "fbm": (22, "fbm", '"profile.hurst" = [0.2, 0.5, 0.8]')}


def profile_name(scene):
    prof = scene.profile
    return prof["kind"] if prof["kind"] != "fbm" else f"fbm H={prof['hurst']:g}"


def ensembles(ds, sw, p, size):
    """The fits of grid point ``p``'s members, ``size`` at a time."""
    point = sw.points()[p]
    sub = ds.sel(dict(zip(sw.dims, point)))
    scene = sw.scene(p)
    y = fit.lengths(sub, "extremal_plug_width", scene.layers)
    pred = theory.predictions(scene, "extremal_plug_width")["beta_predicted"]
    rows = []
    for e in range(y.shape[0] // size):
        row, _ = fit.fit_growth(ds["t"].values, y[e * size:(e + 1) * size], scene.layers,
                                OPTS)
        row["beta_predicted"] = pred
        row["beta_consistent"], _, row["beta_verdict"] = fit.beta_verdict(row)
        rows.append(row)
    return scene, pred, rows


def summary(rows, confidence):
    beta = np.array([r["beta"] for r in rows])
    lo = np.array([r["beta_ci_low"] for r in rows])
    hi = np.array([r["beta_ci_high"] for r in rows])
    others = (beta.sum() - beta) / (beta.size - 1)  # every ensemble's target: the rest
    z = stats.norm.ppf(0.5 + confidence / 2)
    return {"beta": beta.mean(), "sd": beta.std(ddof=1),
            "covered": int(np.sum((lo <= others) & (others <= hi))), "n": beta.size,
            "ratio": np.mean(hi - lo) / (2 * z * beta.std(ddof=1))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", default="coverage", help="folder for the sweep")
    ap.add_argument("--members", type=int, default=50, help="members of one ensemble")
    ap.add_argument("--ensembles", type=int, default=40)
    ap.add_argument("--layers", type=int, nargs="+", default=[1000, 3000, 10000])
    ap.add_argument("--resamples", type=int, default=2000)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    global OPTS
    OPTS = fit.FitOptions(resamples=args.resamples)
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    datasets = []
    for name, (seed, kind, grid) in SWEEPS.items():
        path = folder / f"{name}.toml"
        path.write_text(SWEEP.format(name=name, seed=seed, kind=kind, grid=grid,
                                     members=args.members * args.ensembles,
                                     layers=list(args.layers)))
        # a finished sweep of the same file is read, not run again
        _, ds = sweep_mod.run_file(path, folder / f"{name}.nc", workers=args.workers,
                                   keep_parts=False,
                                   history="scripts/interval_coverage.py")
        datasets.append(ds.load())
    conf = OPTS.confidence
    print(f"{args.ensembles} ensembles of {args.members} members per point; "
          f"{int(100 * conf)}% intervals, {args.resamples} resamples")
    print(f"{'profile':12} {'N':>6} {'beta':>6} {'sd':>6} {'pred':>6} {'coverage':>9} "
          f"{'width/spread':>12} {'excl.':>6}  verdicts where excluded")
    pooled = collections.defaultdict(lambda: [0, 0])
    grids = [(ds, grid_of(ds)) for ds in datasets]
    for ds, sw, p in ((ds, sw, p) for ds, sw in grids for p in range(len(sw.points()))):
        scene, pred, rows = ensembles(ds, sw, p, args.members)
        s = summary(rows, conf)
        name = profile_name(scene)
        pooled[name][0] += s["covered"]
        pooled[name][1] += s["n"]
        excluded = [r for r in rows if r["beta_consistent"] == 0]
        said = collections.Counter(re.sub(r"[-\d.]+", "#", r["beta_verdict"]).split(":")[0]
                                   for r in excluded)
        print(f"{name:12} {scene.layers:>6} {s['beta']:6.3f} {s['sd']:6.3f} {pred:6.3f} "
              f"{s['covered'] / s['n']:9.2f} {s['ratio']:12.2f} "
              f"{len(excluded) / len(rows):6.2f}  "
              + "; ".join(f"{k} ({v})" for k, v in said.most_common()))
    print("pooled over N: " + ", ".join(f"{k} {c / n:.3f} ({c}/{n})"
                                        for k, (c, n) in pooled.items()))


OPTS = None

if __name__ == "__main__":
    main()
