"""Ensemble sweeps run as dask tasks: the journal, resuming, and the run itself.

The sweep file is read by :mod:`.spec`, its cost by :mod:`.plan`, its output
written by :mod:`.combine`; this module runs it. Member ``k`` of grid point ``p``
(flat index, C order over the grid keys as written) draws its profile from
``SeedSequence(seed, spawn_key=(p, k))`` (:func:`dvf.profiles.member_seeds`), so
a result depends only on the master seed, the grid point and the member index:
not on workers, chunking or interruptions.

Each task returns its arrays to the process that runs the sweep, which appends
them to the sweep's journal (``OUT.parts/journal.dvfj``, one file however many
tasks: :mod:`dvf.study.journal`) and into the output's arrays as they arrive;
a rerun skips the tasks the journal holds, so a killed sweep loses nothing
finished, and once the last task is in only the output's write is left
(:func:`dvf.study.combine.write_output`). ``OUT`` carries the scene of every
grid point as it was run, so fits and reports read the dataset alone
(:func:`dvf.study.dataset.grid_of`).

In the dataset each grid key is a dimension with a coordinate named as a valid
identifier (``profile.kind`` -> ``profile_kind``, :func:`dvf.store.dim_name`),
the key itself in the coordinate's ``dvf_key`` attribute:
``ds.sel(profile_kind="white", layers=1000)``.
"""

import functools
import json
import re
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from .. import store
from .._version import __version__
from . import journal
from ..api import run_members
from ..errors import InputError
from .spec import Sweep, load_sweep, read_toml_text
from .combine import Assembly, finished_sweep, made_by, output_attrs, scene_texts, write_output
from .cluster import WorkerWatch, gather, local_cluster


#: layer-runs that :func:`groups` fills a dask task with: a few tens of ms of solver
#: time, so that a Ctrl-C or a lost worker finds short tasks
GROUP_RUNS = 200_000
#: the most tasks :func:`groups` puts into one dask task
GROUP_MAX = 64


def groups(sweep, tasks, workers):
    """``tasks`` in dask tasks of several each, so that small ones do not each pay dask's
    fixed cost (a few ms): consecutive tasks up to :data:`GROUP_RUNS` layer-runs and
    :data:`GROUP_MAX` tasks, and at least four dask tasks per worker where there are
    enough tasks. A task sized by :meth:`Sweep.task_members` fills a dask task alone."""
    most = int(min(GROUP_MAX, max(1, -(-len(tasks) // (4 * max(workers, 1))))))
    out, group, runs = [], [], 0
    for task in tasks:
        work = task[2] * sweep.layers[task[0]]
        if group and (len(group) == most or runs + work > GROUP_RUNS):
            out.append(group)
            group, runs = [], 0
        group.append(task)
        runs += work
    return out + ([group] if group else [])


def parts_dir(output):
    return Path(str(output) + ".parts")


def journal_of(folder):
    """The journal of the parts folder ``folder`` (:mod:`dvf.study.journal`); refused
    where its name, or that of its rewrite, holds something other than a file."""
    path = Path(folder) / journal.NAME
    for name in (path, path.with_name(journal.NAME + ".tmp")):
        if name.is_symlink() or (name.exists() and not name.is_file()):
            raise InputError(str(name), "is not a regular file (dvf keeps a sweep's "
                             "journal there): move it away")
    return journal.Journal(path)


def _acceptor(sweep):
    """Whether a journal record that reads back intact is a task of ``sweep`` by this
    code, with the member indices of its task: what :meth:`Journal.scan` asks."""
    plan = set(sweep.tasks())
    code = store.code_digest()

    def accept(header, members):
        task = tuple(header.get("task", ()))
        if not (task in plan and header.get("sweep_sha256") == sweep.digest
                and header.get("dvf_code_sha256") == code):
            return False
        if members is None:  # a failure note
            return True
        _, first, count = task
        names = {spec[0] for spec in header.get("arrays", [])}
        return (np.array_equal(members, np.arange(first, first + count))
                and set(sweep.observables) <= names and "convergence_time" in names
                and sweep.velocity == ("velocity" in names))
    return accept


def scan(sweep, folder, repair=False):
    """The journal of ``folder`` read against ``sweep``: ``(done, failed, bad)``, the
    records of finished tasks (task -> Record), of tasks whose last attempt failed and
    the count of records that did not verify (recomputed)."""
    records, bad = journal_of(folder).scan(_acceptor(sweep), repair=repair)
    done, failed = {}, {}
    for rec in records:
        if rec.status == "done":
            done[rec.task] = rec
            failed.pop(rec.task, None)
        elif rec.task not in done:
            failed[rec.task] = rec
    return done, failed, bad


def task_arrays(sw, scene, task):
    """Run the members of ``task`` on ``scene``: the arrays of its journal record."""
    p, first, count = task
    res = run_members(scene, seed=sw.seed, members=count, first=first, point=p,
                      velocity=sw.velocity, events=False)
    return store.ensemble_arrays(res, np.arange(first, first + count), sw.observables)


@functools.lru_cache(maxsize=4)
def _worker_sweep(text):
    """The sweep of ``text``, parsed once per worker process (tasks carry only the text)."""
    return Sweep(read_toml_text(text), text, validate=False)


def run_tasks(text, tasks):
    """Run tasks of the sweep ``text`` on a worker; returns the SHA-256 of the worker's
    dvf code and, in order, each task's arrays or, where it raised, the ``repr`` of its
    exception (one task's failure is its own, not its group's)."""
    sw = _worker_sweep(text)
    out = []
    for task in tasks:
        try:
            out.append(task_arrays(sw, sw.scene(task[0]), task))
        except Exception as err:  # noqa: BLE001 -- reported with its task, as dask would
            out.append(repr(err))
    return store.code_digest(), out


def task_header(sweep, task, status, **extra):
    return {"task": list(task), "status": status, "sweep_sha256": sweep.digest,
            "dvf_code_sha256": store.code_digest(), **extra}


def warm_writer():
    """Pay the one-off cost of the first dataset and netCDF write in this process (about
    0.6 s: xarray looks for the array libraries it supports on its first variable, netCDF4
    and HDF5 start up on the first file), so that it does not fall on the output's write.
    """
    with tempfile.TemporaryDirectory() as tmp:
        store.write_netcdf(xr.Dataset({"x": ("member", np.zeros(1))}), Path(tmp) / "warm.nc")


#: the files dvf makes in a parts folder, the journal and the manifest with their
#: temporaries (``--restart`` removes these and nothing else)
OWN_FILES = re.compile(r"(journal\.dvfj|sweep\.json)(\.tmp)?")


def _clear(folder):
    """Remove what dvf made in the parts folder; anything else stays (and so the folder)."""
    for path in folder.iterdir():
        if OWN_FILES.fullmatch(path.name) and path.is_file() and not path.is_symlink():
            path.unlink()
    try:
        folder.rmdir()
    except OSError:  # files dvf did not make are left where they are
        pass


def _remove_temporaries(output):
    """Temporary files of writes that a kill interrupted: the output's, the journal's
    rewrite (the caller holds the lock)."""
    out = Path(output)
    (parts_dir(output) / (journal.NAME + ".tmp")).unlink(missing_ok=True)
    for path in (out.parent if str(out.parent) else Path(".")).glob(f".{out.name}.*.part"):
        if path.is_file() and not path.is_symlink():  # what dvf's writes leave, nothing else
            path.unlink(missing_ok=True)


def check_parts_dir(output):
    """Refuse a parts folder path that holds something other than a folder, or whose
    manifest or journal names hold something other than files."""
    folder = parts_dir(output)
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise InputError(str(folder), "exists and is not a folder (dvf keeps a sweep's parts "
                         "there): move it away")
    manifest = folder / "sweep.json"
    if manifest.is_symlink() or (manifest.exists() and not manifest.is_file()):
        raise InputError(str(manifest), "is not a regular file (dvf keeps the sweep's "
                         "manifest there): move it away")
    journal_of(folder)  # refuses journal names that are not files
    return folder


def check_output_is_ours(sweep, output, restart=False):
    """Refuse an ``output`` that exists and is not this sweep's dataset made by this code
    (another sweep's, a ``dvf run`` dataset, a fits file, any file), unless ``restart``."""
    from ..outputs import describe, read_dataset_facts

    if restart or not Path(output).is_file() or complete(sweep, output):
        return
    raise InputError(str(output), f"exists and holds "
                     f"{describe(read_dataset_facts(output))}, not this sweep's output "
                     "(its sweep file or dvf's code differ): give another name, or "
                     "--restart to replace it")


def prepare(sweep, output, restart=False):
    """Make the parts folder; refuse a changed sweep for an existing output unless ``restart``.

    The caller holds the output's lock (:class:`dvf.store.OutputLock`). Temporary
    files of killed writes are removed here.
    """
    check_output_is_ours(sweep, output, restart)
    folder = check_parts_dir(output)
    manifest = folder / "sweep.json"
    if folder.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError, RecursionError):
            old = None
        if not isinstance(old, dict) or not isinstance(old.get("digest"), str):
            # no manifest, or one dvf cannot read (a kill between the folder and the
            # manifest, or a damaged file): the journal says whose parts these are; its
            # records of this sweep by this code are kept, and the manifest written anew
            done, failed, _ = scan(sweep, folder)
            book = journal_of(folder).path
            empty = not book.exists() or not (done or failed) and book.stat().st_size == 0
            if done or failed or empty:
                manifest.unlink(missing_ok=True)
                old = {"digest": sweep.digest, "code": store.code_digest()}
            else:
                old = {}
        problem = None
        if old.get("digest") != sweep.digest:
            problem = "exists for a different sweep file"
        elif old.get("code") != store.code_digest():
            # parts of other code would be mixed with new ones: not one computation
            problem = (f"has parts made by other dvf code (dvf {old.get('dvf_version', '?')}, "
                       "source changed since)")
        if problem:
            if not restart:
                raise InputError(str(output), f"{problem}; use --restart to discard its "
                                 "parts and start again")
            _clear(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _remove_temporaries(output)
    if not manifest.exists():
        tmp = manifest.with_suffix(".json.tmp")
        tmp.write_text(json.dumps({"digest": sweep.digest, "text": sweep.text,
                                   "dvf_version": __version__, "code": store.code_digest()}))
        tmp.replace(manifest)
    return folder


def status(output):
    """Task counts of a sweep from its journal: ``{"done", "pending", "failed", "bad",
    "tasks", "members_done", "members"}``; ``done``, ``pending`` and ``failed`` add up to
    the tasks, and ``bad`` counts the journal's records that did not verify (their tasks
    are pending, and recomputed on the next run); ``combined`` says the output is the
    sweep's finished dataset, which then holds every task whatever the journal lacks (a
    kill during the clean-up of the parts: a rerun without kept parts recomputes
    nothing). Reads the whole journal; without a manifest, a finished output's counts
    are all done."""
    folder = check_parts_dir(output)
    manifest = folder / "sweep.json"
    finished = finished_sweep(output)

    def all_done(sw):
        tasks = sw.tasks()
        members = sum(t[2] for t in tasks)
        return {"done": len(tasks), "pending": 0, "failed": 0, "bad": 0, "tasks": len(tasks),
                "members_done": members, "members": members, "combined": True}

    try:
        text = json.loads(manifest.read_text())["text"]
        sw = Sweep(read_toml_text(text), text)
    except (OSError, ValueError, KeyError, TypeError, RecursionError, InputError) as err:
        if finished is not None:
            return all_done(finished)
        if not folder.exists():
            raise InputError(str(output), "no sweep parts here (nothing started)") from None
        if not manifest.exists():
            raise InputError(str(manifest), "is missing; rerun the sweep: it resumes from "
                             "the journal's records of its sweep file") from None
        raise InputError(str(manifest), f"is not a manifest dvf can read "
                         f"({type(err).__name__}); rerun the sweep: it resumes from the "
                         "journal's records of its sweep file") from None
    done, failed, bad = scan(sw, folder)
    tasks = sw.tasks()
    return {"done": len(done), "pending": len(tasks) - len(done) - len(failed),
            "failed": len(failed), "bad": bad, "tasks": len(tasks),
            "members_done": sum(t[2] for t in done), "members": sum(t[2] for t in tasks),
            "combined": complete(sw, output)}


def complete(sweep, output):
    """Whether ``output`` is this sweep's finished dataset, made by this code (a rerun
    then has nothing to do, whether or not the parts were kept)."""
    return made_by(output_attrs(output), sweep)


def finished(sweep, output):
    """Whether a run of ``sweep`` into ``output`` has nothing to do: the output is complete
    and its parts were removed (where parts remain, the journal is verified and the output
    written again)."""
    return complete(sweep, output) and not parts_dir(output).exists()


def run(sweep, output, *, client, history, progress=None, restart=False, keep_parts=True,
        worker_timeout=None, echo=None, note=None):
    """Run the pending tasks on a dask ``client`` and write the output; returns
    ``(path, failures)``.

    Tasks return their arrays; this process appends each to the journal as it arrives
    (:mod:`dvf.study.journal`) and into the output's arrays, so that once the last task
    is in, only the output's write is left. ``progress(finished_runs, total_runs,
    work_share)`` is called as tasks finish (failed ones included, so the count reaches
    the total); ``work_share`` weighs each run by its point's layer count (events, and
    steps' cost, grow in proportion), so a bar over it keeps its ETA across points of
    very different size. Without ``keep_parts`` the parts folder is removed once the
    output is written (only what dvf made in it). An output that is already this
    sweep's finished dataset, its parts removed (:func:`finished`), is left as it is,
    unless ``restart``. With ``worker_timeout``, a scheduler left without workers is
    waited for that long (``echo`` says so), then an InputError naming ``--scheduler``
    ends the run with the finished tasks kept. ``note(line)`` is told the phases: the
    tasks to run and those kept, and the output's write with its size.
    """
    from dask.distributed import as_completed

    def nothing_to_run():
        if progress is not None:
            total = sweep.members * sweep.n_points
            progress(total, total, 1.0)
        return Path(output), []

    if not restart and finished(sweep, output):
        return nothing_to_run()
    folder = prepare(sweep, output, restart=restart)
    book = journal_of(folder)
    tasks = sweep.tasks()
    done, _, _ = scan(sweep, folder, repair=True)
    if not restart and not keep_parts and complete(sweep, output) and len(done) < len(tasks):
        # the output holds every task and the journal no longer does (a kill during the
        # clean-up of the parts): nothing to recompute, only the clean-up to finish (with
        # the parts kept, the missing records are recomputed: the journal is repaired)
        _clear(folder)
        return nothing_to_run()
    asm = Assembly(sweep)
    for (task, rec), arrays in zip(done.items(),
                                   book.read_all(list(done.values()), exclude=("velocity",))):
        asm.add(task, arrays, rec)
    pending = [t for t in tasks if t not in done]
    total = sum(t[2] for t in tasks)
    finished_runs = total - sum(t[2] for t in pending)
    weight = {t: t[2] * (sweep.layers[t[0]] if sweep.layers else 1) for t in tasks}
    work_total = float(sum(weight.values()))
    work = work_total - sum(weight[t] for t in pending)
    if note is not None and pending:
        before = f"; {len(tasks) - len(pending)} kept from before" if len(pending) < len(tasks) else ""
        note(f"dvf: {len(pending)} of {len(tasks)} task(s) to run{before}; the workers start "
             "and load the kernels")
    if progress is not None:
        progress(finished_runs, total, work / work_total)
    failures, scenes = [], None
    with book:
        if pending:
            batches = groups(sweep, pending, len(client.scheduler_info().get("workers", {})))
            futures = client.map(run_tasks, [sweep.text] * len(batches), batches, retries=2,
                                 pure=False)
            tasks_of = {fut.key: batch for fut, batch in zip(futures, batches)}
            # while the first tasks run, so that the output's write does not wait for them:
            # the first netCDF write in this process and the points' scenes
            warm_writer()
            scenes = scene_texts(sweep)
            running = as_completed(futures)
            del futures  # each future is let go once its results are in the journal
            watch = None if worker_timeout is None else WorkerWatch(
                client, running, worker_timeout, echo)
            for arrived in running.batches():
                good = [fut for fut in arrived if fut.status == "finished"]
                try:
                    results = dict(zip((fut.key for fut in good),
                                       gather(client, good, worker_timeout)))
                except TimeoutError:  # their worker left with the results: none to wait on
                    watch.lost = True
                    break
                for fut in arrived:
                    batch = tasks_of.pop(fut.key)
                    code, outcomes = results.pop(fut.key, (None, None))
                    if outcomes is None:  # the group itself failed (dask's retries spent)
                        outcomes = [repr(fut.exception())] * len(batch)
                    elif code != store.code_digest():  # results of two builds are not one
                        outcomes = [f"the worker runs other dvf code (dvf source SHA-256 "
                                    f"{code[:12]}..., here {store.code_digest()[:12]}...): "
                                    "install this dvf on the workers"] * len(batch)
                    for task, arrays in zip(batch, outcomes):
                        if isinstance(arrays, str):
                            point = dict(zip(sweep.keys, sweep.points()[task[0]]))  # as written
                            failures.append((point, task, arrays))
                            book.append(task_header(sweep, task, "failed", point=point,
                                                error=arrays))
                        else:
                            asm.add(task, arrays, book.append(task_header(sweep, task, "done"),
                                                              arrays))
                        finished_runs += task[2]
                        work += weight[task]
                        if progress is not None:
                            progress(finished_runs, total, work / work_total)
                del arrived, good, results
            if watch is not None:
                watch.close()
                if watch.lost:
                    raise InputError("--scheduler", f"the scheduler's workers left and none "
                                     f"joined within {worker_timeout:g} s "
                                     f"(--worker-timeout); {kept(sweep, output)} of "
                                     f"{len(tasks)} tasks kept: rerun to resume")
    if failures:
        return None, failures
    if note is not None:
        note(f"dvf: writing {output} ({sweep.output_bytes() / 1e6:.3g} MB before compression)")
    out = write_output(sweep, asm, book, output, history, scenes)
    if not keep_parts:
        _clear(folder)
    return out, []


def kept(sweep, output):
    """How many of ``sweep``'s tasks are finished in the journal of ``output``."""
    return len(scan(sweep, parts_dir(output))[0])


def run_file(path, output, *, client=None, workers=2, restart=False, history=None,
             progress=None, keep_parts=True, note=None):
    """Run the sweep file ``path`` into ``output`` and return ``(sweep, dataset)``.

    The Python entry point for studies: on ``client`` (a ``dask.distributed``
    client), or on a local cluster of ``workers`` processes started and stopped
    here. Holds the output's lock while it runs (:class:`dvf.store.OutputLock`).
    Resumes like ``dvf sweep``; raises :class:`RuntimeError` if a task keeps failing.
    ``progress`` and ``note`` are those of :func:`run`.
    """
    from dask.distributed import Client

    sw = load_sweep(path)
    history = history or f"dvf.study.sweep.run_file({str(path)!r})"
    with store.OutputLock(output):
        if client is None:
            with local_cluster(workers) as cluster, Client(cluster) as own:
                out, failures = run(sw, output, client=own, history=history,
                                    progress=progress, restart=restart,
                                    keep_parts=keep_parts, note=note)
        else:
            out, failures = run(sw, output, client=client, history=history,
                                progress=progress, restart=restart, keep_parts=keep_parts,
                                note=note)
    if failures:
        point, task, err = failures[0]
        raise RuntimeError(f"sweep {sw.name}: {len(failures)} task(s) failed; first at "
                           f"{point}: {err}")
    with xr.open_dataset(out) as ds:
        return sw, ds.load()


