"""The mu(I) step of this checkout against the one of another git revision, side by side
in one process: both solve the same scene, step by step in turn, each from its own
trajectory, so that a change of the machine's speed (these machines change by up to
twice within minutes) falls on both alike.

    python scripts/bench_ab_mu_of_i.py [--against REV] [--scene white|incline|eta]
                                       [--layers N ...] [--steps K] [--repeats R]

The other revision's package (``git archive REV dvf``) is imported under another name
(its modules import one another relatively) from a temporary folder, where its kernels
are compiled first (a minute or so). Scenes: ``white`` and ``incline`` are those of ``scripts/bench_mu_of_i.py``;
``eta`` is the white-noise channel of ``scripts/progress_eta.py`` (a long run: its steps
get cheaper as its plugs grow). Each step is timed alone, the two builds taking turns
first; the fastest of the repeats of each step is kept. Printed: ns per layer and step
of each, their ratio (below 1: this checkout is faster), and how far apart the two
trajectories' last velocities are, over the largest speed (0: bit for bit).
"""

import argparse
import importlib
import io
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

import dvf
from bench_mu_of_i import DT, scenes
from dvf.solvers.stepping import _mui, _plugs
from dvf.solvers.stepping._tv import tv_work

ROOT = Path(__file__).resolve().parent.parent
ETA_CHANNEL = {"width": 1e-3, "density": 1.0, "pressure": 1.0, "mu_s": 0.5,
               "friction": {"law": "mu_of_i", "mu_2": 0.8, "i_0": 0.3},
               "profile": {"kind": "white", "mean": 3.0}}


def other_build(rev, folder):
    """The stepping modules of ``rev``'s package, imported as ``dvf_ab``."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "dvf"],
                          capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(folder, filter="data")
    (Path(folder) / "dvf").rename(Path(folder) / "dvf_ab")
    sys.path.insert(0, str(folder))
    return (importlib.import_module("dvf_ab.solvers.stepping._plugs"),
            importlib.import_module("dvf_ab.solvers.stepping._mui"))


def table_of(scene, n):
    if scene == "eta":
        return dict(ETA_CHANNEL, layers=n)
    return dict(zip(("incline", "white"), (t for _, t in scenes(n))))[scene]


def member(plugs, mui, scene, n, steps):
    """A scene's state and work arrays for one build's step."""
    sc = dvf.Scene.from_dict({**table_of(scene, n),
                              "run": {"t_end": steps * DT, "samples": 2, "dt": DT}})
    m = np.ascontiguousarray(sc.mass, dtype=float)
    law = (sc.mu_s * sc.pressure, sc.mu_2 * sc.pressure, np.asarray(sc.slip_scale, float))
    state = [sc.initial_velocities(1)[0].copy(), np.zeros(n + 1)]
    arrays = (np.zeros(n), (np.zeros((mui.N_WORK, n + 2)), np.zeros((4, n + 2), np.int64)),
              (np.zeros(n + 1), tuple(np.zeros_like(a) for a in tv_work(n))),
              (np.zeros(n), np.zeros(n + 1)), np.zeros(3, np.int64),
              plugs.plug_work(n, np.zeros(3, np.int64)))
    system, plates = (m, law, DT), (sc.plate_a == "rough", sc.plate_b == "rough")

    def step():
        y, scratch, prox, keep, spent, red = arrays
        t0 = time.perf_counter()
        ok = plugs.mui_collapsed(state[0], sc.gz, system, plates, state[1], y, scratch,
                                 prox, keep, spent, red)
        spent_s = time.perf_counter() - t0
        if not ok:
            raise SystemExit(f"{scene}, {n} layers: a step did not solve")
        return spent_s
    return step, state


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="HEAD~1", help="git revision (default HEAD~1)")
    ap.add_argument("--scene", choices=("white", "incline", "eta"), default="white")
    ap.add_argument("--layers", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    if args.steps < 1 or args.repeats < 1 or min(args.layers) < 2:
        ap.error("--steps and --repeats must be at least 1, --layers at least 2")
    if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet",
                       f"{args.against}^{{commit}}"], capture_output=True).returncode:
        ap.error(f"--against: {args.against!r} is not a revision of this repository")
    with tempfile.TemporaryDirectory() as folder:
        builds = ((_plugs, _mui), other_build(args.against, folder))
        for plugs, mui in builds:  # compiled (or loaded) before anything is timed
            step, _ = member(plugs, mui, args.scene, 50, 3)
            for _ in range(3):
                step()
        print(f"{args.scene}, {args.steps} steps of {DT:g} s, fastest of {args.repeats}; "
              f"ns per layer and step")
        print(f"{'N':>9s} {'this checkout':>14s} {args.against:>14s} {'ratio':>7s} "
              f"{'last velocities apart':>22s}")
        for n in args.layers:
            best = [np.full(args.steps, np.inf), np.full(args.steps, np.inf)]
            for _ in range(args.repeats):
                runs = [member(p, m, args.scene, n, args.steps) for p, m in builds]
                for k in range(args.steps):
                    for j in ((0, 1) if k % 2 == 0 else (1, 0)):
                        best[j][k] = min(best[j][k], runs[j][0]())
                apart = (np.abs(runs[0][1][0] - runs[1][1][0]).max()
                         / max(np.abs(runs[1][1][0]).max(), 1e-300))
            a, b = (1e9 * x.mean() / n for x in best)
            print(f"{n:9d} {a:14.1f} {b:14.1f} {a / b:7.3f} {apart:22.1e}")


if __name__ == "__main__":
    main()
