"""The ``dvf`` command line (click).

Exit codes (``docs/formats.md``): 0 success; 2 bad input, reported as one line
naming the key or file, with nothing written; 1 a failure of the run itself.
"""

import os
import shlex
import signal
import sys
import time
from pathlib import Path

import click

from ._version import __version__
from .errors import InputError, RunError


def _fail_input(err):
    click.echo(f"dvf: error: {err}", err=True)
    sys.exit(2)


def _fail_run(err):
    click.echo(f"dvf: run failed: {err}", err=True)
    sys.exit(1)


#: the -q of every command that shows progress (``dvf run`` has its own)
_quiet = click.option("-q", "--quiet", is_flag=True,
                      help="No progress bars or information lines (errors and results only).")

#: options that do not take effect when another is given: not recorded in ``history``
OVERRIDDEN = {"scheduler": ("workers", "threads_per_worker"),
              "fits_path": ("observable", "window", "confidence", "resamples")}


def _history(stamped=True):
    """The ``history`` line of this command: an ISO 8601 UTC timestamp (unless not
    ``stamped``) and the command as run, every option that took effect spelled out
    (defaults included; not the output options such as -q)."""
    from . import store

    ctx = click.get_current_context()
    words = ["dvf", ctx.info_name]
    skip = {"quiet"}
    for key, others in OVERRIDDEN.items():
        if ctx.params.get(key) is not None:
            skip.update(others)
    for param in ctx.command.params:
        if param.name in skip:
            continue
        value = ctx.params.get(param.name)
        if isinstance(param, click.Argument):
            words.append(str(value))
        elif param.is_flag and param.secondary_opts:
            words.append(param.opts[0] if value else param.secondary_opts[0])
        elif param.is_flag:
            if value:
                words.append(param.opts[0])
        elif value is not None:
            words += [max(param.opts, key=len)] + [str(v) for v in (
                value if isinstance(value, tuple) else (value,))]
    return store.history_line(shlex.join(words)) if stamped else shlex.join(words)


def check_output(path, option="-o", inputs=()):
    """:func:`dvf.outputs.check_path`: refuse an output path before any work starts."""
    from .outputs import check_path

    return check_path(path, option, inputs)


_OVERWRITE = click.option("--overwrite", is_flag=True,
                          help="Replace an existing output that is not this job's own.")


class Progress:
    """A click progress bar over the work of a run (``progress(done, total, member_fraction,
    work)`` of the solvers), shown once the run passes ``delay`` s. The solvers report
    the share of work done, not of simulated time, so click's ETA (remaining share at
    the mean rate so far) holds."""

    def __init__(self, members, delay=2.0, label="simulating"):
        self.members = members
        self.delay = delay
        self.label = label
        self.start = time.perf_counter()
        self.bar = None
        self.shown = 0

    def __call__(self, done, total, member_fraction, work):
        if self.bar is None:
            if time.perf_counter() - self.start < self.delay:
                return
            self.bar = click.progressbar(length=1000, label=self.label, file=sys.stderr,
                                         show_eta=True, show_percent=True)
            self.bar.__enter__()
            # click's ETA is the mean rate since the bar began: start it from the run's start
            self.bar.start = self.bar.start - (time.perf_counter() - self.start)
        frac = (done + min(max(member_fraction, 0.0), 1.0)) / total
        target = min(1000, int(1000 * frac))
        if target > self.shown:
            self.bar.update(target - self.shown)
            self.shown = target

    def close(self, finished=True):
        """End the bar: at 100% when the run ``finished``, where it stood otherwise."""
        if self.bar is not None:
            if finished:
                self.bar.update(1000 - self.shown)
            self.bar.__exit__(None, None, None)
            self.bar = None


#: what Ctrl-C outside a sweep's tasks says: every output is written whole or not at all
INTERRUPTED = "dvf: interrupted; nothing half-written (rerun the same command)"


def exit_now(code, line=None):
    """End this process at once (Ctrl-C): ``line`` on stderr, this process's children (a
    local cluster's workers) killed, no teardown (dask's would print and take seconds);
    what is on disk is whole (atomic writes, a journal whose torn end is cut off)."""
    import logging

    logging.disable(logging.CRITICAL)
    if line:
        click.echo(line, err=True)
    try:
        import psutil

        for child in psutil.Process().children(recursive=True):
            try:
                child.kill()
            except psutil.Error:
                pass
    finally:
        sys.stderr.flush()
        sys.stdout.flush()
        os._exit(code)


def entry():
    """The console script (``dvf``): :func:`main`, with Ctrl-C at any phase one line and
    exit 130 (click would print ``Aborted!`` and exit 1)."""
    try:
        code = main.main(standalone_mode=False)
    except click.exceptions.Abort:  # click's form of a KeyboardInterrupt
        exit_now(130, "\n" + INTERRUPTED)
    except KeyboardInterrupt:
        exit_now(130, "\n" + INTERRUPTED)
    except click.exceptions.ClickException as err:
        err.show()
        sys.exit(err.exit_code)
    sys.exit(code if isinstance(code, int) else 0)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dvf")
def main():
    """Exact simulation of da Vinci fluids: layers coupled by Coulomb friction."""


class _SolversListed(click.Command):
    """A command whose help ends with the registered solvers, each in one line (read
    when the help is shown, so that the command line itself does not load them)."""

    def format_epilog(self, ctx, formatter):
        from .solvers import SOLVERS

        with formatter.section("Solvers ([run] solver)"):
            formatter.write_dl([(name, SOLVERS[name].description) for name in SOLVERS])


@main.command(cls=_SolversListed)
@click.argument("scene_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(), help="netCDF file to write.")
@click.option("--member", default=0, show_default=True,
              type=click.IntRange(min=0, max=2**62),
              help="Member of the profile's random stream to run.")
@click.option("--seed", default=None, type=click.IntRange(min=0, max=2**63 - 1),
              help="Master seed (default: the profile's seed key).")
@click.option("--velocity/--no-velocity", default=True, show_default=True,
              help="Keep velocity(t, layer).")
@click.option("--events/--no-events", default=True, show_default=True,
              help="Keep the event log.")
@click.option("--forces/--no-forces", default=False, show_default=True,
              help="Keep interface_force(t, interface).")
@_OVERWRITE
@click.option("-q", "--quiet", is_flag=True, help="No progress bar or summary.")
def run(scene_file, output, member, seed, velocity, events, forces, overwrite, quiet):
    """Run SCENE_FILE (TOML) and write the dataset to OUTPUT."""
    from . import api, outputs, store

    try:
        scene = api.as_scene(scene_file)
        used_seed = scene.profile.get("seed", 0) if seed is None else seed

        def same_run(attrs, names):  # this scene, member, seed, kept variables and code
            return (attrs.get("scene_sha256") == scene.digest()
                    and attrs.get("member") == member and attrs.get("seed") == used_seed
                    and attrs.get("dvf_code_sha256") == store.code_digest()
                    and ("velocity" in names) == velocity
                    and ("interface_force" in names) == forces)

        path = outputs.claim(output, same_run, inputs=[scene_file], overwrite=overwrite)
    except InputError as err:
        _fail_input(err)
    progress = None if quiet else Progress(1)
    try:
        ds = api.simulate(scene, member=member, seed=seed, velocity=velocity, forces=forces,
                          events=events, progress=progress, history=_history())
    except RunError as err:
        _fail_run(err)
    except InputError as err:  # found once the profile exists: overflowing initial
        _fail_input(err)       # velocities, or a solver limit (regularized eps)
    except KeyboardInterrupt:
        if progress is not None:
            progress.close(finished=False)
        exit_now(130, "\ndvf: interrupted; nothing written")
    if progress is not None:
        progress.close()
    store.write_netcdf(ds, path)
    if not quiet:
        ct = ds.attrs["convergence_time"]
        from .solvers import WORK_COUNTERS, get

        what = WORK_COUNTERS[get(scene.solver).work]
        click.echo(f"{path}: {scene.layers} layers, {ds.attrs['event_count']} {what}, "
                   f"convergence_time = {ct:.6g} s, ambiguous_onsets = "
                   f"{ds.attrs['ambiguous_onsets']}", err=True)
    click.echo(str(path))  # the result, on stdout, as every command's (-q keeps it)


@main.command()
@click.option("-o", "--output", default="dvf-demo", show_default=True, type=click.Path(),
              help="Folder for the sweep, its fits and the report.")
@click.option("--members", default=100, show_default=True, type=click.IntRange(min=2),
              help="Members per grid point.")
@click.option("--layers", default=3000, show_default=True, type=click.IntRange(min=10),
              help="Largest layer count (the grid has N/10, N/3 and N).")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(min=1),
              help="Worker processes of the local dask cluster.")
@_OVERWRITE
@_quiet
def demo(output, members, layers, workers, overwrite, quiet):
    """The default job: a small built-in sweep, its fit and its Markdown report."""
    from .study import demo as demo_mod

    try:
        folder = demo_mod.prepare(output, overwrite)
    except InputError as err:
        _fail_input(err)
    with _RunBar("demo sweep", quiet=quiet) as progress:
        report = demo_mod.run(folder, members=members, layers=layers, history=_history(),
                              echo=_info(quiet), workers=workers,
                              progress=progress)
    click.echo(str(report))


def _info(quiet):
    """The echo of information lines (on stderr), or one that drops them with -q."""
    return (lambda s: None) if quiet else (lambda s: click.echo(s, err=True))


class _RunBar:
    """Progress bar of a sweep: ``progress(done, total)`` over points or runs, or
    ``progress(done, total, share)`` where the bar measures the share of the work done
    (its ETA then holds across grid points of very different cost) and shows the runs."""

    def __init__(self, label, unit="runs", quiet=False):
        self.label = label
        self.unit = unit
        self.quiet = quiet
        self.bar = None
        self.shown = 0
        self.done = 0

    def __call__(self, done, total, share=None):
        if self.quiet:
            return
        self.done = done
        if self.bar is None:
            self.bar = click.progressbar(
                length=total if share is None else 1000, file=sys.stderr, show_eta=True,
                label=f"{self.label} ({total} {self.unit})", show_pos=share is None,
                item_show_func=None if share is None else
                (lambda _: f"{self.done}/{total} {self.unit}"))
            self.bar.__enter__()
        at = done if share is None else int(round(1000 * share))
        self.bar.update(at - self.shown, current_item=done)
        self.shown = at

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)


@main.command()
@click.argument("sweep_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(), help="netCDF file to write.")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(min=1),
              help="Worker processes of the local dask cluster.")
@click.option("--threads-per-worker", default=1, show_default=True, type=click.IntRange(min=1),
              help="Threads of each worker process (the solvers run one member per thread).")
@click.option("--scheduler", default=None, help="Address of an existing dask scheduler "
              "(tcp://HOST:PORT, or tls://HOST:PORT with dask's TLS settings) instead of a "
              "local cluster.")
@click.option("--connect-timeout", default=30.0, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="Seconds to wait for --scheduler to answer.")
@click.option("--worker-timeout", default=60.0, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="Seconds to wait for a worker of --scheduler (at the start, and when "
              "the workers leave mid-sweep) before giving up; the finished tasks are kept.")
@click.option("--restart", is_flag=True, help="Discard the parts of a different sweep.")
@click.option("--dry-run", is_flag=True, help="Print the plan (tasks, memory, output size, "
              "run time from a short calibration) and stop; nothing is written.")
@click.option("--keep-parts", is_flag=True, help="Keep OUTPUT.parts/ (the journal) once "
              "the output is written (default: removed; a rerun of a finished sweep has "
              "nothing to do).")
@click.option("--force", is_flag=True, help="Run even where a task's memory or the output's "
              "size exceeds what the plan finds available.")
@_quiet
def sweep(sweep_file, output, workers, threads_per_worker, scheduler, connect_timeout,
          worker_timeout, restart, dry_run, keep_parts, force, quiet):
    """Run the ensemble sweep SWEEP_FILE (TOML) and write OUTPUT; a rerun resumes."""
    from dask.distributed import Client

    from . import store
    from .study import plan as plan_mod, sweep as sweep_mod

    lock = store.OutputLock(output, echo=lambda s: click.echo(s, err=True))  # even with -q
    try:
        path = check_output(output, inputs=[sweep_file])
        with _RunBar("validating the grid", unit="points", quiet=quiet) as bar:
            sw = sweep_mod.load_sweep(sweep_file, progress=bar)
        sweep_mod.check_parts_dir(path)
        sweep_mod.check_output_is_ours(sw, path, restart)
        if not restart and not dry_run and sweep_mod.finished(sw, path):
            _info(quiet)(f"dvf: {path} is already this sweep's finished dataset: nothing to run")
            click.echo(str(path))
            return
        if dry_run:
            plan = plan_mod.plan(sw, workers=workers)
            click.echo(plan_mod.format_plan(plan))
            plan_mod.check_plan(plan, path.parent, force)
            return
        client = _connect(scheduler, connect_timeout, worker_timeout) if scheduler else None
        plan = plan_mod.plan(sw, workers=_worker_count(client, workers),
                              worker_memory=_worker_memory(client))
        plan_mod.check_plan(plan, path.parent, force)
        lock.acquire()
    except InputError as err:
        _fail_input(err)
    _info(quiet)(f"dvf: {plan_mod.format_plan(plan)}")
    cluster = None
    try:
        try:
            sweep_mod.prepare(sw, path, restart=restart)
        except InputError as err:
            if client is not None:
                client.close()
            _fail_input(err)
        if client is None:
            cluster = sweep_mod.local_cluster(workers, threads_per_worker)
            client = Client(cluster)
            _info(quiet)(f"dvf: local dask cluster of {workers} worker(s); dashboard "
                         f"{cluster.dashboard_link}")
        def interrupted(*_):
            kept = sweep_mod.kept(sw, path)
            lock.release()
            exit_now(130, f"\ndvf: interrupted; {kept} of {len(sw.tasks())} tasks kept; "
                     f"resume with: {shlex.join(['dvf'] + sys.argv[1:])}")

        # while tasks run, Ctrl-C ends the process from its handler: a KeyboardInterrupt
        # raised there could land in a dask object's __del__, which swallows it
        previous = signal.signal(signal.SIGINT, interrupted)
        try:
            with _RunBar(f"sweep {sw.name}", quiet=quiet) as progress:
                out, failures = sweep_mod.run(
                    sw, path, client=client, history=_history(), progress=progress,
                    keep_parts=keep_parts, restart=restart,
                    worker_timeout=worker_timeout if scheduler else None,
                    echo=lambda line: click.echo(line, err=True))
        except InputError as err:  # the scheduler's workers left and none came back:
            lock.release()         # no teardown (the client would wait on the scheduler)
            exit_now(2, f"dvf: error: {err.key}: {err.problem}")
        except KeyboardInterrupt:  # one raised before the handler took over
            interrupted()
        finally:
            signal.signal(signal.SIGINT, previous)
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
    finally:
        lock.release()
    for point, task, err in failures:
        click.echo(f"dvf: task {task} at {point} failed: {err}", err=True)
    if failures:
        click.echo(f"dvf: {len(failures)} task(s) failed; the others are kept, rerun to retry",
                   err=True)
        sys.exit(1)
    click.echo(str(out))


def _worker_count(client, workers):
    if client is None:
        return workers
    return max(len(client.scheduler_info().get("workers", {})), 1)


def _worker_memory(client):
    """The smallest memory limit of a scheduler's workers (None: local, or unknown)."""
    if client is None:
        return None
    limits = [w.get("memory_limit") or 0 for w in client.scheduler_info().get("workers", {}).values()]
    limits = [m for m in limits if m > 0]
    return min(limits) if limits else None


def _connect(address, connect_timeout=30.0, worker_timeout=60.0):
    """A client of the dask scheduler at ``address``, or an InputError naming --scheduler."""
    from dask.distributed import Client

    scheme = address.split("://", 1)[0] if "://" in address else ""
    if scheme not in ("tcp", "tls"):
        raise InputError("--scheduler", f"{address!r} is not a dask scheduler address "
                         "(tcp://HOST:PORT or tls://HOST:PORT)")
    host = address.split("://", 1)[1].rsplit(":", 1)[0].strip("[]")
    if scheme == "tcp" and not (host.startswith("127.") or host in ("localhost", "::1")):
        click.echo(f"dvf: warning: {address} is not encrypted (dask sends pickled Python): "
                   "use tls:// with dask's security settings across machines", err=True)
    if scheme == "tls":
        from distributed.security import Security

        sec = Security()  # dask's configuration: distributed.comm.tls.*
        if not (sec.tls_ca_file and sec.tls_client_cert):
            raise InputError("--scheduler", f"{address} needs dask's TLS settings "
                             "(distributed.comm.tls.ca-file, .client.cert, .client.key)")
    import threading

    made = {}

    def connect():  # in a thread: a server that accepts and never answers must not hang us
        try:
            made["client"] = Client(address, timeout=connect_timeout)
        except BaseException as err:  # noqa: BLE001 (any failure is the address's)
            made["error"] = err

    thread = threading.Thread(target=connect, daemon=True)
    thread.start()
    thread.join(connect_timeout + 5.0)
    if thread.is_alive():
        exit_now(2, f"dvf: error: --scheduler: {address} did not answer as a dask scheduler "
                 f"within {connect_timeout:g} s (--connect-timeout)")
    if "error" in made:
        err = made["error"]
        raise InputError("--scheduler", f"cannot reach {address} as a dask scheduler "
                         f"({type(err).__name__}: {err})".splitlines()[0][:300])
    client = made["client"]
    try:
        client.wait_for_workers(1, timeout=worker_timeout)
    except Exception:  # dask's TimeoutError, or the scheduler gone meanwhile
        client.close()
        raise InputError("--scheduler", f"no worker joined the scheduler at {address} within "
                         f"{worker_timeout:g} s (--worker-timeout)") from None
    return client


@main.command("status")
@click.argument("output", type=click.Path())
def status_cmd(output):
    """Task and member counts of a sweep OUTPUT, from its journal (each record verified)."""
    from .study import sweep as sweep_mod

    try:
        st = sweep_mod.status(output)
    except InputError as err:
        _fail_input(err)
    click.echo(f"tasks: done {st['done']}  pending {st['pending']}  failed {st['failed']}  "
               f"bad {st['bad']} (of {st['tasks']}); members done {st['members_done']} "
               f"of {st['members']}" + ("; combined into the output" if st.get("combined")
                                        else ""))
    if st.get("combined") and st["done"] < st["tasks"]:
        click.echo(f"the output holds every task; the journal lacks {st['tasks'] - st['done']}"
                   " (a rerun without --keep-parts only removes the parts; with it, it "
                   "recomputes them into the journal)")
    elif st["bad"]:
        click.echo(f"dvf: {st['bad']} journal record(s) did not verify; their tasks are "
                   "recomputed on the next run", err=True)


def _fit_options(observable, window, confidence, resamples, saturation):
    from .study import fit as fit_mod

    opts = fit_mod.FitOptions(observable=observable, window=tuple(window) if window else None,
                              confidence=confidence, resamples=resamples,
                              saturation=saturation)
    try:
        opts.check()
    except InputError as err:  # name the option as the user typed it
        raise InputError(f"--{err.key}", err.problem)
    return opts


def fits_name(dataset):
    """The default fits file of a sweep dataset: ``X.nc`` -> ``X.fits.nc``; any other
    name gains ``.fits.nc`` whole (``run.v1`` -> ``run.v1.fits.nc``)."""
    path = Path(dataset)
    stem = path.name[:-3] if path.name.endswith(".nc") else path.name
    return str(path.with_name(stem + ".fits.nc"))


def _open_sweep_dataset(path):
    import xarray as xr

    if not Path(path).is_file():
        raise InputError(str(path), "no such file")
    try:
        with xr.open_dataset(path) as ds:
            ds = ds.load()
    except Exception as err:  # not netCDF, truncated
        raise InputError(str(path), f"cannot be read as netCDF ({type(err).__name__})")
    if "sweep" not in ds.attrs:
        raise InputError(str(path), "is not a dvf sweep dataset (no 'sweep' attribute)")
    if "convergence_time" not in ds or "member" not in ds.dims:
        raise InputError(str(path), "is not a dvf sweep dataset (no members: a fits file? "
                         "give the sweep's own dataset)")
    return ds


def _fit_click_options(fn):
    from .study.fit import LENGTHS

    fn = click.option("--saturation", default=0.25, show_default=True,
                      type=click.FloatRange(0, 1, min_open=True),
                      help="Windows end where the mean length passes this fraction of "
                      "the layer count.")(fn)
    fn = click.option("--resamples", default=2000, show_default=True,
                      type=click.IntRange(min=100), help="Bootstrap resamples.")(fn)
    fn = click.option("--confidence", default=0.95, show_default=True,
                      type=click.FloatRange(0, 1, min_open=True, max_open=True),
                      help="Level of every interval.")(fn)
    fn = click.option("--window", nargs=2, type=float, default=None, metavar="START END",
                      help="Fit window in seconds (default: found from the data by Lepski's rule).")(fn)
    fn = click.option("--observable", default="extremal_plug_width", show_default=True,
                      type=click.Choice(list(LENGTHS)), help="Length to fit against time.")(fn)
    return fn


@main.command("fit")
@click.argument("dataset", type=click.Path(dir_okay=False))
@click.option("-o", "--output", default=None, type=click.Path(),
              help="Fits dataset to write [default: DATASET with .fits.nc].")
@_fit_click_options
@_OVERWRITE
@_quiet
def fit_cmd(dataset, output, observable, window, confidence, resamples, saturation,
            overwrite, quiet):
    """Growth exponents and convergence times of a sweep DATASET, with intervals."""
    from .study import fit as fit_mod
    from .study.report import tables as report_tables
    from . import outputs, store

    out = output or fits_name(dataset)
    try:
        opts = _fit_options(observable, window, confidence, resamples, saturation)
        outputs.check_path(out, "-o", inputs=[dataset])
        ds = _open_sweep_dataset(dataset)

        def same_fit(attrs, names):  # fits of this sweep with these options
            return (attrs.get("sweep_sha256") == ds.attrs.get("sweep_sha256")
                    and attrs.get("options") == fit_mod.options_text(opts)
                    and attrs.get("dvf_version") == __version__)

        path = outputs.claim(out, same_fit, inputs=[dataset], overwrite=overwrite)
    except InputError as err:
        _fail_input(err)
    try:
        # refused here: e.g. an observable the sweep did not keep
        fits = fit_mod.fit_dataset(ds, opts, history=_history(stamped=False))
    except InputError as err:
        _fail_input(err)
    store.write_netcdf(fits, path)
    click.echo(report_tables.format_table(fits))
    _info(quiet)(f"fits: {path}")


@main.command("report")
@click.argument("dataset", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Folder for report.md and its figures.")
@click.option("--fits", "fits_path", default=None, type=click.Path(dir_okay=False),
              help="Fits from `dvf fit` [default: fit now with the options below].")
@_fit_click_options
@_OVERWRITE
@_quiet
def report_cmd(dataset, output, fits_path, observable, window, confidence, resamples,
               saturation, overwrite, quiet):
    """A Markdown report with PNG figures of a sweep DATASET and its fits."""
    from .study import fit as fit_mod
    from .study import report as report_mod

    try:
        opts = _fit_options(observable, window, confidence, resamples, saturation)
        ds = _open_sweep_dataset(dataset)
        fits = None if fits_path is None else report_mod.open_fits(fits_path, ds)
        report_mod.claim_folder(output, ds, inputs=[dataset] + ([fits_path] if fits_path
                                                                 else []),
                                overwrite=overwrite)
        if fits is None:
            fits = fit_mod.fit_dataset(ds, opts)
    except InputError as err:
        _fail_input(err)
    path = report_mod.write_report(ds, fits, output, echo=_info(quiet))
    click.echo(str(path))


@main.command("check")
@click.option("--quick", is_flag=True, help="Only the cases CI runs (all but N = 10^6).")
@click.option("-o", "--output", default="check.nc", show_default=True, type=click.Path(),
              help="netCDF file for the table.")
@_OVERWRITE
@_quiet
def check_cmd(quick, output, overwrite, quiet):
    """Run the catalogue of stiff and extreme cases with every solver; exit 1 on a failure."""
    from .check import catalogue as check_mod
    from . import outputs, store

    try:  # an earlier check's table is this job's own
        path = outputs.claim(output, lambda attrs, names: attrs.get("title") == check_mod.TITLE,
                             overwrite=overwrite)
    except InputError as err:
        _fail_input(err)
    ds = check_mod.run(quick=quick, echo=_info(quiet))
    ds.attrs["history"] = _history()
    store.write_netcdf(ds, path)
    click.echo(check_mod.table(ds))
    passed, skipped, failed = check_mod.counts(ds)
    click.echo(f"{passed} passed, {skipped} skipped, {failed} failed; table: {path}", err=True)
    if failed:
        sys.exit(1)


@main.group()
def bench():
    """Benchmarks (they print figures; nothing is asserted)."""


@bench.command("event")
@click.option("--members", default=1000, show_default=True, type=click.IntRange(min=1),
              help="Channels of the many-channel batch.")
@click.option("--layers", default=1000, show_default=True, type=click.IntRange(min=2),
              help="Layers of each channel of the batch.")
@click.option("--big", default=1_000_000, show_default=True, type=click.IntRange(min=2),
              help="Layers of the single large channel.")
@click.option("--repeat", default=3, show_default=True, type=click.IntRange(min=1),
              help="Runs of each measurement; the best is reported.")
@click.option("--scaling", is_flag=True,
              help="Instead: ns per event on one channel of 10^3 layers up to --max-layers, "
                   "with the cost of a cache miss at each size and the fitted exponent.")
@click.option("--max-layers", default=10**7, show_default=True,
              type=click.IntRange(min=10**3), help="Largest channel of --scaling.")
def bench_event(members, layers, big, repeat, scaling, max_layers):
    """Events per second per core of the exact solver, and memory per layer."""
    from .bench import event as bench_mod

    if scaling:
        sizes = [10**k for k in range(3, 11) if 10**k <= max_layers]
        bench_mod.scaling_benchmark(sizes=sizes, repeat=repeat, echo=click.echo)
        return
    bench_mod.event_benchmark(members=members, layers=layers, big=big, repeat=repeat,
                              echo=click.echo)


@bench.command("work-precision")
@click.option("-o", "--output", default="work-precision", show_default=True,
              type=click.Path(file_okay=False), help="Folder for the dataset, figure and table.")
@click.option("--limit", default=60.0, show_default=True, type=click.FloatRange(min=0.1),
              help="Wall-clock seconds allowed to each regularised run.")
@click.option("--repeat", default=3, show_default=True, type=click.IntRange(min=1),
              help="Runs of each measurement; the best is reported.")
@click.option("--quick", is_flag=True, help="Three scenes, a shorter ladder and two prox sizes.")
@_OVERWRITE
@_quiet
def bench_work_precision(output, limit, repeat, quick, overwrite, quiet):
    """Error against run time of every solver on fixed scenes, against the exact solution."""
    from . import outputs, store
    from .bench import workprec

    folder = Path(output)
    try:  # an earlier benchmark's folder is this job's own (its report says so first)
        outputs.claim_folder(folder, ("work_precision.nc", "work_precision.png", "report.md"),
                             lambda path: outputs.first_line_is(folder / "report.md",
                                                                workprec.REPORT_TITLE),
                             overwrite=overwrite)
    except InputError as err:
        _fail_input(err)
    folder.mkdir(parents=True, exist_ok=True)
    ds, condat = workprec.run(limit=limit, repeat=repeat, quick=quick, echo=_info(quiet))
    ds.attrs["history"] = _history()
    store.write_netcdf(ds, folder / "work_precision.nc")
    workprec.figure(ds, folder / "work_precision.png")
    text = workprec.report(ds, condat, limit)
    (folder / "report.md").write_text(text)
    click.echo(text)


if __name__ == "__main__":
    entry()
