"""The exact solver in a pipe against a channel of the same N and profile: ns per event.

    python scripts/bench_pipe.py [--layers 10000 100000] [--repeat 3]

For each N, white noise and a random walk, it runs the same profile three ways in one
process, alternating, and keeps the fastest of each: a channel between rough plates, a
pipe of uniform shells with a rough wall as dvf runs it (docs/model.md proves that no
cluster of such a pipe can split, so its internal scans are skipped), and the same pipe
with the full split checks forced on (``split_checks=True``, how dvf ran every pipe
before). The pipe's two runs must agree bit for bit (velocities, observables, event
logs); the table gives ns per event and the ratios to the channel. The aim: a pipe at
most 1.5 x a channel. Figures vary with the machine's load: compare the ratios.
"""

import argparse
import math
import time

import numpy as np

import dvf
from dvf.solvers import event


def scene(n, kind, geometry):
    return dvf.Scene.from_dict({
        "geometry": geometry, "layers": n, "width": 1e-3, "density": 1500.0,
        "pressure": 100.0, "mu_d": 0.3, "mu_s": 0.5, "plate_b": "rough",
        **({"plate_a": "rough"} if geometry == "channel" else {}),
        "profile": {"kind": kind, "mean": 5.0, "amplitude": 1.0, "seed": 3},
        "run": {"t_end": 10.0, "samples": 41, "spacing": "log", "t_first": 1e-5}})


def timed(sc, v0, **kw):
    t0 = time.perf_counter()
    res = event.solve(sc, v0, velocity=True, events=True, **kw)
    return (time.perf_counter() - t0) / max(int(res.work_count.sum()), 1) * 1e9, res


def same(a, b):
    return (np.array_equal(a.velocity, b.velocity, equal_nan=True)
            and all(np.array_equal(a.observables[k], b.observables[k], equal_nan=True)
                    for k in a.observables)
            and all(np.array_equal(a.events[k], b.events[k]) for k in a.events)
            and np.array_equal(a.convergence_time, b.convergence_time, equal_nan=True))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    small = scene(50, "white", "pipe")
    timed(small, small.initial_velocities(1))  # compiled or loaded before timing
    print("ns per event, the fastest of each; the pipe's two runs compared bit for bit")
    print(f"{'profile':12s} {'N':>8s} {'channel':>8s} {'pipe':>8s} {'checked':>8s} "
          f"{'pipe/ch':>8s} {'chk/ch':>8s} identical")
    for n in args.layers:
        for kind in ("white", "random_walk"):
            ch, pp = scene(n, kind, "channel"), scene(n, kind, "pipe")
            v0 = ch.initial_velocities(1)
            best = [math.inf] * 3
            runs = [None] * 3
            for _ in range(args.repeat):
                for i, (sc, kw) in enumerate(((ch, {}), (pp, {}),
                                              (pp, {"split_checks": True}))):
                    ns, res = timed(sc, v0, **kw)
                    best[i] = min(best[i], ns)
                    runs[i] = res
            print(f"{kind:12s} {n:8d} {best[0]:8.0f} {best[1]:8.0f} {best[2]:8.0f} "
                  f"{best[1] / best[0]:8.2f} {best[2] / best[0]:8.2f} "
                  f"{same(runs[1], runs[2])}", flush=True)


if __name__ == "__main__":
    main()
