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
from ..jit import jit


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
    echo(f"memory: solver state {event.state_bytes_per_layer(big):.1f} B/layer; peak allocated "
         f"during the (b) run {peak / big:.1f} B/layer (the state, and mu_d P and mu_s P where "
         "they differ between interfaces, which they do not here; no velocity or event output)")
    return {"ensemble": rate, "ensemble_61": rate61, "ensemble_log": rate_log, "big": rate_b,
            "bytes_per_layer": peak / big}


@jit
def _chase(nxt, steps):
    j = 0
    for _ in range(steps):
        j = nxt[j]
    return j


def random_cycle(n, seed=0):
    """``nxt`` of one cycle through all of ``0..n-1`` in random order."""
    order = np.random.default_rng(seed).permutation(n)
    nxt = np.empty(n, np.int64)
    nxt[order] = np.roll(order, -1)
    return nxt


def load_latency(nbytes, steps=1_000_000, seed=0):
    """Nanoseconds of one dependent memory load in a random cycle over ``nbytes``: what a
    cache miss costs at that working-set size on this machine."""
    nxt = random_cycle(max(int(nbytes) // 8, 2), seed)
    _chase(nxt, 1000)
    seconds, _ = best_of(lambda: _chase(nxt, steps), 2)
    return 1e9 * seconds / steps


def scaling_benchmark(sizes=(10**3, 10**4, 10**5, 10**6, 10**7), repeat=3, echo=print):
    """Print ns per event on white channels of each size, the load latency at the size of
    the solver state, and the fitted exponent of a member's run time against N from 10^4
    up. Below 10^6 layers a batch of 10^6 / N members is run, so that the front end's
    fixed cost per call (about 0.5 ms) does not count."""
    echo(f"exact event solver, white channels, best of {repeat} after a warm-up, one core")
    echo(f"{'N':>10} {'members':>7} {'events':>10} {'s':>8} {'ns/event':>9} {'load ns':>8} "
         f"{'loads/event':>11}")
    warm = white_channel(sizes[0])
    event.solve(warm, warm.initial_velocities(1), velocity=False, events=False)
    rows = []
    for n in sizes:
        scene = white_channel(n)
        members = max(1, 10**6 // n)
        v0 = scene.initial_velocities(members)
        seconds, res = best_of(lambda: event.solve(scene, v0, velocity=False, events=False),
                               repeat)
        events = int(res.work_count.sum())
        latency = load_latency(event.state_bytes_per_layer(n) * n)
        ns = 1e9 * seconds / events
        rows.append((n, seconds / members))
        echo(f"{n:>10} {members:>7} {events:>10} {seconds:>8.3f} {ns:>9.0f} {latency:>8.1f} "
             f"{ns / latency:>11.1f}")
    fit = [(n, s) for n, s in rows if n >= 10**4]
    slope = np.nan
    if len(fit) >= 2:
        slope = np.polyfit(np.log([n for n, _ in fit]), np.log([s for _, s in fit]), 1)[0]
        echo(f"a member's run time ~ N^{slope:.2f} over N = {fit[0][0]}..{fit[-1][0]}; "
             "load ns: one dependent load in a random cycle over the solver state's bytes")
    return {"rows": rows, "exponent": slope}
