"""Benchmarks of the exact solver (``dvf bench event``): figures printed, nothing asserted.

Events per second per core on white-noise channels (both plates rough, every
layer moving down faster than the plates, so the run is the merge-only path of
``docs/model.md``, exact dynamics), and the memory the solver needs per layer. Each figure
is the best of ``repeat`` runs after a warm-up run that compiles the kernel.
"""

import time
import tracemalloc

import numpy as np

from ..scene import Scene
from ..solvers import event


def white_channel(layers, samples=2, spacing="linear", t_end=1e6):
    """The benchmark scene: ``layers`` layers of white-noise velocities around 5 m/s."""
    run = {"t_end": t_end, "samples": samples}
    if spacing == "log":
        run.update(spacing="log", t_first=1e-6)
    return Scene.from_dict({
        "layers": layers, "width": 1e-3, "density": 1500.0, "pressure": 100.0,
        "mu_d": 0.3, "mu_s": 0.5,
        "profile": {"kind": "white", "mean": 5.0, "amplitude": 1.0, "seed": 1},
        "run": run,
    })


def best_of(fn, repeat):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _rate(scene, v0, repeat, **kw):
    event.solve(scene, v0[:1], velocity=False, events=False)  # warm-up: compile / load
    seconds, res = best_of(lambda: event.solve(scene, v0, **kw), repeat)
    n_events = int(res.work_count.sum())
    return seconds, n_events, n_events / seconds


def event_benchmark(members=1000, layers=1000, big=1_000_000, repeat=3, echo=print):
    """Print events/s/core for an ensemble and for one large channel, and bytes per layer."""
    echo(f"exact event solver, best of {repeat} after a warm-up, one core")
    scene = white_channel(layers)
    v0 = scene.initial_velocities(members)
    s, ne, rate = _rate(scene, v0, repeat, velocity=False, events=False)
    echo(f"(a) {members} members x {layers} layers, counts at 2 times:  "
         f"{ne} events in {s:.3f} s = {rate / 1e6:.2f} M events/s")
    scene61 = white_channel(layers, samples=61, spacing="log")
    s, ne, rate61 = _rate(scene61, v0, repeat, velocity=False, events=False)
    echo(f"    same with all observables at 61 log-spaced times:      "
         f"{ne} events in {s:.3f} s = {rate61 / 1e6:.2f} M events/s")
    s, ne, rate_log = _rate(scene, v0, repeat, velocity=False, events=True)
    echo(f"    same, counts at 2 times, with the full event log:      "
         f"{ne} events in {s:.3f} s = {rate_log / 1e6:.2f} M events/s")
    scene_b = white_channel(big)
    vb = scene_b.initial_velocities(1)
    s, ne, rate_b = _rate(scene_b, vb, repeat, velocity=False, events=False)
    echo(f"(b) one channel of {big} layers:                          "
         f"{ne} events in {s:.3f} s = {rate_b / 1e6:.2f} M events/s")
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    event.solve(scene_b, vb, velocity=False, events=False)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    echo(f"memory: solver state {event.state_bytes_per_layer()} B/layer; peak allocated "
         f"during the (b) run {peak / big:.1f} B/layer (inputs m, mu_d P, mu_s P included, "
         "no velocity or event output)")
    return {"ensemble": rate, "ensemble_61": rate61, "ensemble_log": rate_log, "big": rate_b,
            "bytes_per_layer": peak / big}
