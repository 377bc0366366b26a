"""What a sweep will cost before it runs: tasks, memory, output size and run time.

:func:`plan` sizes a sweep and times a short calibration of real tasks on this
machine; :func:`format_plan` is the line ``dvf sweep`` and ``--dry-run`` print;
:func:`check_plan` refuses a task larger than a worker's memory or an output
larger than the free disk. Nothing here runs the sweep itself.
"""

import json
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from .. import store
from . import journal
from ..errors import InputError, RunError
from ..scene import BYTES_PER_LAYER, Scene, available_memory
from .sweep import task_arrays, task_header, warm_writer


def _calibration_scene(sweep, p, layers):
    """The scene of point ``p`` at ``layers`` layers (None where the profile fixes N)."""
    table = json.loads(sweep.scene(p).to_json())
    if table["profile"].get("kind") == "values" or isinstance(table.get("density"), list) \
            or any(isinstance(table.get(k), list) for k in ("mu_d", "mu_s")):
        return None
    table["layers"] = layers
    try:
        return Scene.from_dict(table)
    except InputError:
        return None


#: the start of a local cluster, its workers' loading of dvf and of cached kernels, and
#: its shutdown at the end (s), which the plan cannot time without starting one
#: (``scripts/plan_accuracy.py`` measures it beside this figure)
START_SECONDS = 2.5


def seconds_so_far():
    """Seconds since this process started (its interpreter, imports and whatever ran
    since), from the kernel's clock since boot (``/proc``: the process's start and the
    uptime, to 10 ms), or 0 where the system does not say. A plan printed by a command
    counts them: a user's wait starts when the command does."""
    import os

    try:
        with open("/proc/self/stat") as f:  # the start is field 22, after the name's ")"
            start = float(f.read().rsplit(")", 1)[1].split()[19]) / os.sysconf("SC_CLK_TCK")
        with open("/proc/uptime") as f:
            return max(float(f.read().split()[0]) - start, 0.0)
    except (OSError, ValueError, IndexError):
        return 0.0


def plan(sweep, workers=2, calibrate=True, worker_memory=None, local=True):
    """What a sweep will cost, before it runs: a dict of points, tasks, members per task,
    bytes per task and of the output (uncompressed), and seconds of compute.

    The run time comes from a short calibration on this machine, real tasks run
    here into a temporary journal (scene, members, record appended):

    - a task of one member and of four at the point with the fewest layers give the
      fixed cost of a task (its scene, arrays and journal record) and of a member;
    - one member at the point with the most layers, at up to 20 000 layers (and at
      up to 200 000 where the grid goes beyond: the cost of an event grows with N
      as the stack leaves the caches, and is extrapolated as a power of N from
      these two), gives events per layer and seconds per event;
    - writing a one-member dataset gives the fixed cost of the output's write, and
      its bytes are taken at :data:`WRITE_RATE`.

    Every point is then costed as its tasks' fixed costs plus ``members x (member
    cost + layers x events/layer x s/event)``, its events taken as proportional to
    its layers (the merge-only channels' N - 1; scenes that split cost more, and the
    estimate is then low). ``seconds`` is the total over the workers and
    ``wall_seconds`` the elapsed time: the kernels' loading (timed here), the start of a
    ``local`` cluster (:data:`START_SECONDS`, assumed; an existing scheduler's workers
    load the kernels instead, timed as here), the tasks shared over ``workers``, then
    the output's write, which runs in this process. Not counted: dask's scheduling
    (about 1.5 ms a task, small tasks sent in groups: :func:`groups`).
    ``worker_memory``: bytes one worker may use (default: available memory /
    ``workers``).
    """
    tasks = sweep.tasks()
    per_task = sweep.task_members()
    nt = len(sweep.times)
    n_max = max(sweep.layers)
    n_obs = len(sweep.observables) + 4  # observables and the per-member scalars
    task_bytes = per_task * (8 * nt * (n_obs + (n_max if sweep.velocity else 0))
                             + 8 * n_max) + BYTES_PER_LAYER * (n_max + 1)
    out_bytes = sweep.output_bytes()
    out = {"points": sweep.n_points, "tasks": len(tasks), "members_per_task": per_task,
           "task_bytes": task_bytes, "output_bytes": out_bytes,
           "worker_memory": worker_memory or available_memory() / max(workers, 1),
           "events_per_layer": np.nan, "seconds_per_event": np.nan, "seconds_per_task": np.nan,
           "seconds_per_member": np.nan, "event_cost_exponent": 0.0, "load_seconds": np.nan,
           "combine_seconds": np.nan, "seconds": np.nan, "wall_seconds": np.nan,
           "workers": workers, "start_seconds": START_SECONDS if local else np.nan,
           "local": local}
    if calibrate:
        try:
            out.update(_calibrate(sweep, tasks, workers, out_bytes))
            # the workers' start: a local cluster's (assumed), or an existing one's kernels
            out["start_seconds"] = START_SECONDS if local else out["load_seconds"]
            out["wall_seconds"] += out["start_seconds"]
        except RunError:  # a calibration member itself ran out of its budget: no estimate
            pass
    return out


#: bytes per second assumed for the output's write (zlib level 4) in the plan
WRITE_RATE = 100e6


def _calibrate(sweep, tasks, workers, plan_bytes):
    """The cost model of :func:`plan`, measured here (``plan_bytes``: the output's)."""
    import time

    layers = np.asarray(sweep.layers, dtype=float)

    def scene_at(p, n):
        if n < sweep.layers[p]:
            return _calibration_scene(sweep, p, n) or sweep.scene(p)
        return sweep.scene(p)

    with tempfile.TemporaryDirectory() as tmp, journal.Journal(Path(tmp) / journal.NAME) as book:
        def timed(scene, members, repeat=1):
            """Best seconds of a task of ``members`` on ``scene`` (its run and its journal
            record), its events per member and its arrays."""
            best = np.inf
            for _ in range(repeat):
                t0 = time.perf_counter()
                arrays = task_arrays(sweep, scene, (0, 0, members))
                book.append(task_header(sweep, (0, 0, members), "done"), arrays)
                best = min(best, time.perf_counter() - t0)
            return best, float(arrays["event_count"].sum()) / members, arrays

        p_small, p_big = int(np.argmin(layers)), int(np.argmax(layers))
        small = scene_at(p_small, 2000)
        t0 = time.perf_counter()
        timed(small, 1)  # the kernels compiled or loaded
        load = time.perf_counter() - t0
        one, e_small, arrays = timed(small, 1, repeat=3)
        four, _, _ = timed(small, 4, repeat=3)
        # the output's write: a one-member dataset's fixed cost (the first write in this
        # process is paid while the tasks run), then the bytes at an assumed 100 MB/s
        warm_writer()
        t0 = time.perf_counter()
        store.write_netcdf(xr.Dataset({name: xr.Variable(store.MEMBER_DIMS[:a.ndim], a)
                                       for name, a in arrays.items() if name != "member"}),
                           Path(tmp) / "out.nc")
        write = time.perf_counter() - t0
        member = max((four - one) / 3, 0.0)  # a member's own cost at the small point
        fixed = max(one - member, 0.0)

        def event_cost(n):
            big = scene_at(p_big, n)
            sec, e, _ = timed(big, 1, repeat=2 if n <= 20_000 else 1)
            extra = e - e_small
            # far more events than the small point: the difference of the two; small
            # scenes, where timing noise can make that difference vanish: the whole time
            for cost in ((sec - one) / extra if extra > 0.5 * e else 0.0,
                         (sec - fixed) / max(e, 1.0), sec / max(e, 1.0)):
                if cost > 0:
                    break
            return cost, e / big.layers, big.layers

        b1, per_layer, n1 = event_cost(min(sweep.layers[p_big], 20_000))
        exponent = 0.0
        if sweep.layers[p_big] > n1:
            b2, per_layer, n2 = event_cost(min(sweep.layers[p_big], 200_000))
            if n2 > n1 and b1 > 0 and b2 > 0:
                exponent = float(np.clip(np.log(b2 / b1) / np.log(n2 / n1), 0.0, 0.5))
            b1, n1 = b2, n2
    member_cost = sweep.members * float(np.sum(
        member + layers * per_layer * b1 * (layers / n1) ** exponent))
    seconds = member_cost + len(tasks) * fixed
    combine = write + plan_bytes / WRITE_RATE
    from ..solvers import SOLVERS, WORK_COUNTERS

    unit = WORK_COUNTERS[SOLVERS[sweep.scene(p_big).solver].work]  # what the solver counts
    return {"events_per_layer": per_layer, "seconds_per_event": b1, "work_unit": unit,
            "event_cost_exponent": exponent, "seconds_per_task": fixed,
            "seconds_per_member": member, "load_seconds": load, "combine_seconds": combine,
            "seconds": seconds, "wall_seconds": load + seconds / max(workers, 1) + combine}


def total_seconds(pl, so_far):
    """The elapsed time of the whole command the plan is printed by: ``so_far`` (seconds
    since it started, :func:`seconds_so_far`: its start, imports and the plan's own
    calibration, which loaded the kernels here) and what is still to come (the workers'
    start and stop, the compute shared over them, the output's write)."""
    return so_far + pl["wall_seconds"] - pl["load_seconds"]


def format_plan(pl, so_far=None):
    """The plan in one line (``so_far``: seconds the command has run, counted in the
    total; None: the plan's own costs only, the kernels' loading here included)."""
    mib = 2.0**20
    unit = pl.get("work_unit", "events")
    line = (f"plan: {pl['points']} point(s), {pl['tasks']} task(s) of up to "
            f"{pl['members_per_task']} member(s), about {pl['task_bytes'] / mib:.3g} MiB per "
            f"task, output about {pl['output_bytes'] / mib:.3g} MiB before compression")
    if np.isfinite(pl["seconds"]):
        start = (f"{pl['start_seconds']:.2g} s to start and stop them" if pl["local"] else
                 f"{pl['start_seconds']:.2g} s for them to load the kernels")
        if so_far is None:
            head = (f"about {_duration(pl['wall_seconds'])} on {pl['workers']} worker(s) "
                    f"({pl['load_seconds']:.2g} s to load the kernels here, {start}, ")
        else:
            head = (f"about {_duration(total_seconds(pl, so_far))} in all on "
                    f"{pl['workers']} worker(s) ({_duration(so_far)} so far: dvf's start and "
                    f"this plan; then {start}, ")
        line += (f", {head}{pl['seconds']:.3g} s of compute, "
                 f"{pl['combine_seconds']:.2g} s to write the output; calibrated here: "
                 f"{pl['events_per_layer']:.3g} {unit} per layer, "
                 f"{1e9 * pl['seconds_per_event']:.3g} ns per {unit.split()[-1].rstrip('s')}, "
                 f"{1e3 * pl['seconds_per_task']:.2g} ms per task)")
    return line


def _duration(seconds):
    """``seconds`` for a person: s, min or h."""
    if seconds < 10:
        return f"{seconds:.2g} s"
    if seconds < 120:
        return f"{seconds:.0f} s"  # (.2g would print 105 s as 1e+02 s)
    if seconds < 7200:
        return f"{seconds / 60:.3g} min"
    return f"{seconds / 3600:.3g} h"


def check_plan(pl, folder, force=False):
    """Refuse (InputError, unless ``force``) a task larger than a worker's memory, or an
    output larger than the free space of its folder."""
    import shutil

    if force:
        return
    if pl["task_bytes"] > pl["worker_memory"]:
        raise InputError("sweep.members_per_task", f"a task needs about "
                         f"{pl['task_bytes'] / 2**30:.3g} GiB, more than a worker's "
                         f"{pl['worker_memory'] / 2**30:.3g} GiB: set fewer members per task "
                         "or keep no velocity (--force to run anyway)")
    free = shutil.disk_usage(folder).free
    if 2 * pl["output_bytes"] > free:  # the parts and the combined output
        raise InputError("-o", f"the parts and the output need up to "
                         f"{2 * pl['output_bytes'] / 2**30:.3g} GiB before compression; "
                         f"{free / 2**30:.3g} GiB is free in {folder} (--force to run anyway)")
