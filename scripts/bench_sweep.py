"""Overhead of the sweep layer: N runs through `dvf sweep` against one direct solver call.

    python scripts/bench_sweep.py [--runs 10000] [--layers 1000] [--no-memory]
                                  [--tasks 10000] [--only-tasks]

All in one script run, the same members (same seeds) of a white-noise channel:

1. the direct solver call in this process (profiles included; kernel loaded
   beforehand), one core;
2. the sweep layer (`dvf.study.sweep.run`, what `dvf sweep` calls: planning,
   tasks on a dask worker process, a netCDF part per task, combining into one
   file) on a running local cluster of one worker process with one thread
   that has loaded the kernel and written a first netCDF file (as has this
   process): the ratio to (1) is the per-run overhead of the sweep layer; the
   same on two workers for the speed-up;
3. the `dvf sweep` command end to end in a fresh process (Python start-up,
   imports, cluster start-up, kernel loading and the first netCDF write in the
   worker included: the fixed cost of a sweep, whatever its size), beside
   the direct call of (1) run the same way, in a fresh process;
4. peak resident memory of the process running the sweep and of its worker,
   each in a fresh process, for the same runs cut into more and more tasks;
5. many small tasks (``--tasks``, one member of 100 layers each) on the warm
   cluster of one worker: the elapsed time per task beyond the direct call of
   the same members (what dask, the journal and the bookkeeping cost a task;
   the sweep's own process runs beside the worker, on the other core), the
   time from the last task's result to the written output, and the files left
   in the parts folder. ``--only-tasks`` runs this alone (it also runs on a
   build before the journal, with ``PYTHONPATH`` pointing at it, for a side by
   side comparison).
"""

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dvf import profiles
from dvf.study import sweep as sweep_mod
from dvf.solvers import event

TEMPLATE = """\
[sweep]
name = "bench"
members = {runs}
seed = 1
{chunk}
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


#: (1) as a fresh process would run it: imports and kernel loading included
DIRECT = """
import numpy as np
from dvf import profiles
from dvf.study import sweep
from dvf.solvers import event
scene = sweep.load_sweep({path!r}).scene(0)
seeds = profiles.member_seeds(1, {runs}, point=0)
v0 = profiles.generate(scene.profile, scene.layers, scene.width, seeds)
event.solve(scene, v0, velocity=False, events=False)
"""


def _warm():
    """Start-up of a process: load the kernel and make the first dataset and netCDF
    write (what the first task would otherwise pay once per worker, and the combine
    once per sweep process; measured in (3))."""
    from dvf.bench import event as bench

    scene = bench.white_channel(10)
    event.solve(scene, scene.initial_velocities(1), velocity=False, events=False)
    sweep_mod.warm_writer()
    return True


def _cluster(workers):
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    client = Client(cluster)
    client.run(_warm)
    return cluster, client


def _sweep_file(folder, runs, layers, per_task=None, name="bench.toml"):
    path = Path(folder) / name
    chunk = f"members_per_task = {per_task}" if per_task else ""
    path.write_text(TEMPLATE.format(runs=runs, layers=layers, chunk=chunk))
    return path


def _timed_sweep(path, out, workers):
    sw = sweep_mod.load_sweep(path)
    cluster, client = _cluster(workers)
    try:
        t0 = time.perf_counter()
        _, failures = sweep_mod.run(sw, out, client=client, history="bench_sweep")
        seconds = time.perf_counter() - t0
        assert not failures, failures
    finally:
        client.close()
        cluster.close()
    return seconds, len(sw.tasks())


def memory_probe(path, out):
    """Run one sweep here; print peak RSS (MiB) of this process and of its worker as JSON."""
    sw = sweep_mod.load_sweep(path)
    cluster, client = _cluster(1)
    try:
        sweep_mod.run(sw, out, client=client, history="bench_sweep")
        worker = max(client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
                     .values())
    finally:
        client.close()
        cluster.close()
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"tasks": len(sw.tasks()), "client": own / 1024, "worker": worker / 1024}))


def many_tasks(folder, tasks, workers=1):
    """(5): ``tasks`` one-member tasks of 100 layers; returns the figures as a dict."""
    path = _sweep_file(folder, tasks, 100, per_task=1, name="many.toml")
    sw = sweep_mod.load_sweep(path)
    scene = sw.scene(0)
    seeds = profiles.member_seeds(1, tasks, point=0)
    t0 = time.perf_counter()
    v0 = profiles.generate(scene.profile, scene.layers, scene.width, seeds)
    event.solve(scene, v0, velocity=False, events=False)
    direct = time.perf_counter() - t0
    out = Path(folder) / "many.nc"
    cluster, client = _cluster(workers)
    last = []

    def progress(done, total, share):
        if done == total:
            last.append(time.perf_counter())
    try:
        t0 = time.perf_counter()
        _, failures = sweep_mod.run(sw, out, client=client, history="bench_sweep",
                                    progress=progress)
        end = time.perf_counter()
        assert not failures, failures
    finally:
        client.close()
        cluster.close()
    files = sum(1 for _ in sweep_mod.parts_dir(out).iterdir())
    return {"tasks": tasks, "seconds": end - t0, "direct": direct,
            "per_task_ms": 1e3 * ((end - t0) - direct) / tasks, "after_last": end - last[-1],
            "files": files}


def print_many(fig):
    print(f"(5) {fig['tasks']} tasks of one 100-layer member, 1 worker x 1 thread, warm "
          f"cluster: {fig['seconds']:.1f} s (direct call {fig['direct']:.2f} s)")
    print(f"    per task beyond the solver: {fig['per_task_ms']:.2f} ms; from the last "
          f"task's result to the output: {fig['after_last']:.2f} s; files in the parts "
          f"folder: {fig['files']}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--layers", type=int, default=1000)
    ap.add_argument("--no-memory", action="store_true", help="skip the memory figures")
    ap.add_argument("--memory-probe", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--tasks", type=int, default=10_000, help="tasks of (5)")
    ap.add_argument("--only-tasks", action="store_true", help="run (5) alone")
    args = ap.parse_args()
    if args.only_tasks:
        _warm()
        with tempfile.TemporaryDirectory() as tmp:
            print_many(many_tasks(tmp, args.tasks))
        return
    if args.memory_probe:
        memory_probe(*args.memory_probe)
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = _sweep_file(tmp, args.runs, args.layers)
        scene = sweep_mod.load_sweep(path).scene(0)
        seeds = profiles.member_seeds(1, args.runs, point=0)
        _warm()
        t0 = time.perf_counter()
        v0 = profiles.generate(scene.profile, scene.layers, scene.width, seeds)
        res = event.solve(scene, v0, velocity=False, events=False)
        direct = time.perf_counter() - t0
        del v0
        layer1, tasks = _timed_sweep(path, Path(tmp) / "one.nc", 1)
        layer2, _ = _timed_sweep(path, Path(tmp) / "two.nc", 2)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "dvf.cli", "sweep", str(path), "-o",
                        str(Path(tmp) / "cli.nc"), "--workers", "1", "--threads-per-worker",
                        "1"], check=True, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        cli = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", DIRECT.format(path=str(path), runs=args.runs)],
                       check=True, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        fresh = time.perf_counter() - t0
        print(f"{args.runs} runs of {args.layers} layers "
              f"({int(res.work_count.sum())} events), {tasks} tasks")
        print(f"(1) direct solver call, one core (profiles included):   {direct:6.2f} s")
        print(f"(2) sweep layer, 1 worker x 1 thread, warm cluster:     {layer1:6.2f} s"
              f"   ratio to (1): {layer1 / direct:.2f}")
        print(f"    sweep layer, 2 workers x 1 thread, warm cluster:    {layer2:6.2f} s"
              f"   ratio to (1): {layer2 / direct:.2f}")
        print(f"(3) `dvf sweep --workers 1` end to end, fresh process: {cli:6.2f} s"
              f"   (fixed start-up: {cli - layer1:.2f} s)")
        print(f"    the direct call end to end, fresh process:          {fresh:6.2f} s"
              f"   ratio of the two: {cli / fresh:.2f}")
        if not args.no_memory:
            memory(tmp, args)
        print_many(many_tasks(tmp, args.tasks))


def memory(tmp, args):
    """(4): peak resident memory of the sweep's process and its worker."""
    print("(4) peak resident memory, same runs, each in a fresh process:")
    runs_per_task = [args.runs // t for t in (5, 50, 500) if args.runs // t >= 1]
    for per_task in runs_per_task:
        probe = _sweep_file(tmp, args.runs, args.layers, per_task, f"m{per_task}.toml")
        out = subprocess.run([sys.executable, __file__, "--memory-probe", str(probe),
                              str(Path(tmp) / f"m{per_task}.nc")], check=True,
                             capture_output=True, text=True).stdout
        fig = json.loads(out.strip().splitlines()[-1])
        print(f"    {fig['tasks']:5d} tasks of {per_task:5d} runs: sweep process "
              f"{fig['client']:6.0f} MiB, worker {fig['worker']:6.0f} MiB")


if __name__ == "__main__":
    main()
