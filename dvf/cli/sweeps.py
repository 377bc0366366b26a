"""``dvf sweep`` (on a local dask cluster or an existing scheduler) and ``dvf status``."""

import shlex
import signal
import sys

import click

from ..errors import InputError
from .app import main
from .progress import compiling_note
from .common import QUIET, RunBar, check_output, command_history, exit_now, fail_input, info


@main.command()
@click.argument("sweep_file", type=click.Path(dir_okay=False))
@click.argument("overrides", nargs=-1, metavar="[KEY=VALUE]...")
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
@QUIET
def sweep(sweep_file, overrides, output, workers, threads_per_worker, scheduler,
          connect_timeout, worker_timeout, restart, dry_run, keep_parts, force, quiet):
    """Run the ensemble sweep SWEEP_FILE (TOML) and write OUTPUT; a rerun resumes.

    KEY=VALUE words set keys of the sweep file (grid.layers=[1000,2000],
    sweep.members=10, base.mu_d=0.35); they are kept in the dataset's sweep text, so a
    rerun with the same ones resumes and one with others is another sweep."""
    from dask.distributed import Client

    from .. import store
    from ..study import plan as plan_mod, sweep as sweep_mod

    lock = store.OutputLock(output, echo=lambda s: click.echo(s, err=True))  # even with -q
    try:
        path = check_output(output, inputs=[sweep_file])
        with RunBar("validating the grid", unit="points", quiet=quiet) as bar:
            sw = sweep_mod.load_sweep(sweep_file, progress=bar, overrides=overrides)
        sweep_mod.check_parts_dir(path)
        sweep_mod.check_output_is_ours(sw, path, restart)
        if not restart and not dry_run and sweep_mod.finished(sw, path):
            info(quiet)(f"dvf: {path} is already this sweep's finished dataset: nothing to run")
            click.echo(str(path))
            return
        if dry_run:
            plan = plan_mod.plan(sw, workers=workers)
            # (a run would spend what this command has so far again: start and plan)
            click.echo(plan_mod.format_plan(plan, so_far=plan_mod.seconds_so_far()))
            plan_mod.check_plan(plan, path.parent, force)
            return
        client = _connect(scheduler, connect_timeout, worker_timeout) if scheduler else None
        note = compiling_note(sw.solvers)
        if note:
            info(quiet)(note)
        plan = plan_mod.plan(sw, workers=_worker_count(client, workers),
                              worker_memory=_worker_memory(client), local=client is None)
        plan_mod.check_plan(plan, path.parent, force)
        lock.acquire()
    except InputError as err:
        fail_input(err)
    info(quiet)(f"dvf: {plan_mod.format_plan(plan, so_far=plan_mod.seconds_so_far())}")
    cluster = None
    try:
        try:
            sweep_mod.prepare(sw, path, restart=restart)
        except InputError as err:
            if client is not None:
                client.close()
            fail_input(err)
        if client is None:
            info(quiet)(f"dvf: starting a local dask cluster of {workers} worker(s)")
            cluster = sweep_mod.local_cluster(workers, threads_per_worker)
            client = Client(cluster)
            info(quiet)(f"dvf: local dask cluster of {workers} worker(s); dashboard "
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
            with RunBar(f"sweep {sw.name}", quiet=quiet) as progress:
                out, failures = sweep_mod.run(
                    sw, path, client=client, history=command_history(), progress=progress,
                    keep_parts=keep_parts, restart=restart,
                    worker_timeout=worker_timeout if scheduler else None,
                    echo=lambda line: click.echo(line, err=True), note=progress.note)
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


#: seconds a refused connection to --scheduler is tried again (a scheduler just starting)
#: before dvf says nothing listens there; dask's own client would wait --connect-timeout
REFUSED_RETRY = 3.0


def _listening(address, host, port, within):
    """An InputError naming --scheduler where nothing can listen at ``address`` (``host``,
    ``port``): its host does not resolve, or every TCP connection to it is refused for
    ``within`` seconds. Anything else (a connection, or one that times out) is left to
    dask's client and --connect-timeout."""
    import socket
    import time

    until = time.monotonic() + within
    while True:
        try:
            with socket.create_connection((host, port), timeout=within):
                return
        except socket.gaierror as err:
            raise InputError("--scheduler", f"cannot resolve {host!r} in {address} "
                             f"({err.strerror})") from None
        except ConnectionRefusedError:
            if time.monotonic() >= until:
                raise InputError("--scheduler", f"nothing listens at {address} (connection "
                                 f"refused for {within:g} s)") from None
            time.sleep(0.25)
        except OSError:  # timed out, or no route: dask's client says what it finds
            return


def _connect(address, connect_timeout=30.0, worker_timeout=60.0):
    """A client of the dask scheduler at ``address``, or an InputError naming --scheduler."""
    from dask.distributed import Client

    scheme = address.split("://", 1)[0] if "://" in address else ""
    if scheme not in ("tcp", "tls"):
        raise InputError("--scheduler", f"{address!r} is not a dask scheduler address "
                         "(tcp://HOST:PORT or tls://HOST:PORT)")
    if scheme == "tls":
        from distributed.security import Security

        sec = Security()  # dask's configuration: distributed.comm.tls.*
        if not (sec.tls_ca_file and sec.tls_client_cert):
            raise InputError("--scheduler", f"{address} needs dask's TLS settings "
                             "(distributed.comm.tls.ca-file, .client.cert, .client.key)")
    from distributed.comm.addressing import parse_host_port

    try:
        host, port = parse_host_port(address.split("://", 1)[1])
    except ValueError:
        port = 0
    if not 0 < port < 65536:
        raise InputError("--scheduler", f"{address} names no port (tcp://HOST:PORT, a PORT "
                         "from 1 to 65535)")
    _listening(address, host, port, min(REFUSED_RETRY, connect_timeout))
    if scheme == "tcp" and not (host.startswith("127.") or host in ("localhost", "::1")):
        click.echo(f"dvf: warning: {address} is not encrypted (dask sends pickled Python): "
                   "use tls:// with dask's security settings across machines", err=True)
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
    from ..study import sweep as sweep_mod

    try:
        st = sweep_mod.status(output)
    except InputError as err:
        fail_input(err)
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
