"""Overhead of the sweep layer: N runs through `dvf sweep` against one direct solver call.

    python scripts/bench_sweep.py [--runs 10000] [--layers 1000]

Both sides run the same members (same seeds) on one core: the sweep on a local
dask cluster of one worker process with one thread, the direct call in this
process. Prints both times and their ratio, and the sweep's peak memory.
"""

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dvf import profiles
from dvf import sweep as sweep_mod
from dvf.solvers import event

TEMPLATE = """\
[sweep]
name = "bench"
members = {runs}
seed = 1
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
[base.run]
t_end = 1000000.0
samples = 2
[output]
observables = ["cluster_count"]
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--layers", type=int, default=1000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(TEMPLATE.format(runs=args.runs, layers=args.layers))
        sw = sweep_mod.load_sweep(path)
        scene = sw.scenes[0]
        seeds = [np.random.SeedSequence(1, spawn_key=(0, k)) for k in range(args.runs)]
        event.solve(scene, profiles.generate(scene.profile, scene.layers, scene.width,
                                             seeds[:2]), velocity=False, events=False)
        t0 = time.perf_counter()
        v0 = profiles.generate(scene.profile, scene.layers, scene.width, seeds)
        res = event.solve(scene, v0, velocity=False, events=False)
        direct = time.perf_counter() - t0
        out = Path(tmp) / "bench.nc"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "dvf.cli", "sweep", str(path), "-o", str(out),
                        "--workers", "1", "--threads-per-worker", "1"], check=True,
                       stderr=subprocess.DEVNULL)
        swept = time.perf_counter() - t0
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"{args.runs} runs of {args.layers} layers ({int(res.event_count.sum())} events), "
          f"{len(sw.tasks())} tasks")
    print(f"direct solver call (profiles included): {direct:.2f} s")
    print(f"dvf sweep, 1 worker x 1 thread, start-up and combining included: {swept:.2f} s")
    print(f"ratio sweep / direct: {swept / direct:.2f}")
    print(f"peak resident memory of a sweep process: {peak:.0f} MiB")


if __name__ == "__main__":
    main()
