"""First compilation of a solver's kernels: how long, where, and what compiles twice.

    python scripts/bench_compile.py [--solver event] [--top 15]

Runs one small solve of the solver in a fresh process with an empty numba cache
(a temporary ``NUMBA_CACHE_DIR``), so everything compiles, and records numba's
compile events. Prints the time of that first solve, the functions that took
longest (inclusive: a function's time contains its callees' compilation), and
every function compiled for more than one set of argument types (counted from
the copies each holds once the solve is done). A second copy
usually means a call passes a literal or an int32 where another passes an int64,
or a literal True or False where another passes a bool (see ``dvf/jit.py``); each
copy costs its full compile time again. To time another build's copy, run this from
outside the repository with PYTHONPATH at that copy (inside, the child process
imports the checkout's own dvf first).
The exact solver's first solve took 108 s before such copies were removed and
73 s after (2026-12-17, 2-core build machine).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, sys, time
from collections import Counter
from numba.core import event as ev
from dvf import Scene
from dvf.bench.event import white_channel
import dvf.solvers as solvers

solver = sys.argv[1]
scene = Scene.from_dict(dict(white_channel(100).source,
                             run={"solver": solver, "t_end": 1e-3, "samples": 2}))
v0 = scene.initial_velocities(2)
with ev.install_recorder("numba:compile") as rec:
    t0 = time.perf_counter()
    solvers.solve(scene, v0, velocity=True)
    total = time.perf_counter() - t0
open_at, spent, copies = {}, Counter(), Counter()
for ts, e in rec.buffer:  # a compilation nested in one of the same function counts once
    name = e.data["dispatcher"].py_func.__module__ + "." + e.data["dispatcher"].py_func.__qualname__
    stack = open_at.setdefault(name, [])
    if e.is_start:
        if not stack:
            copies[name] += 1
        stack.append(ts)
    else:
        start = stack.pop()
        if not stack:
            spent[name] += ts - start
# the copies each function holds once the solve is done (counting its compile events
# above missed some)
import importlib, pkgutil, dvf
for info in pkgutil.walk_packages(dvf.__path__, "dvf."):
    if info.name.endswith("__main__"):
        continue
    module = importlib.import_module(info.name)
    for attr in vars(module).values():
        if hasattr(attr, "overloads") and hasattr(attr, "py_func"):
            name = attr.py_func.__module__ + "." + attr.py_func.__qualname__
            copies[name] = max(copies[name], len(attr.overloads))
print(json.dumps({"total": total, "spent": spent, "copies": copies}))
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solver", default="event",
                    help="a [run] solver name: event (the exact solver), stepping, regularized")
    ap.add_argument("--top", type=int, default=15, help="functions to list")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="dvf-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        proc = subprocess.run([sys.executable, "-c", CHILD, args.solver], env=env,
                              capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(proc.stderr.strip().splitlines()[-1] if proc.stderr else "child failed")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"{args.solver}: first solve with an empty cache {res['total']:.1f} s")
    print("longest compilations (inclusive of callees), s:")
    for name, s in sorted(res["spent"].items(), key=lambda kv: -kv[1])[:args.top]:
        print(f"  {s:7.1f}  {name}" + (f"  ({res['copies'][name]} copies)"
                                       if res["copies"][name] > 1 else ""))
    twice = {k: c for k, c in res["copies"].items() if c > 1 and not k.startswith("numba.")}
    print("compiled more than once: " + (", ".join(f"{k} x{c}" for k, c in sorted(twice.items()))
                                          or "none"))


if __name__ == "__main__":
    main()
