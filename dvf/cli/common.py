"""What every ``dvf`` command shares: error exits, the history line, output checks, the
progress bar, the exit on Ctrl-C and the ``-q`` and ``--overwrite`` options."""

import os
import shlex
import sys
import time

import click

from .progress import Bar


def fail_input(err):
    click.echo(f"dvf: error: {err}", err=True)
    sys.exit(2)


def fail_run(err):
    click.echo(f"dvf: run failed: {err}", err=True)
    sys.exit(1)


#: the -q of every command that shows progress (``dvf run`` has its own)
QUIET = click.option("-q", "--quiet", is_flag=True,
                   help="No progress bars or information lines (errors and results only).")

#: options that do not take effect when another is given: not recorded in ``history``
OVERRIDDEN = {"scheduler": ("workers", "threads_per_worker"),
              "fits_path": ("observable", "window", "confidence", "resamples")}


def command_history(stamped=True):
    """The ``history`` line of this command: an ISO 8601 UTC timestamp (unless not
    ``stamped``) and the command as run, every option that took effect spelled out
    (defaults included; not the output options such as -q)."""
    from .. import store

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
            words += [str(v) for v in value] if isinstance(value, tuple) else [str(value)]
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
    from ..outputs import check_path

    return check_path(path, option, inputs)


OVERWRITE = click.option("--overwrite", is_flag=True,
                          help="Replace an existing output that is not this job's own.")


#: what a run's bar shows in place of the time left while its share of work is a guess (a
#: member whose clusters can split, before one has finished); 79 columns in all
UNKNOWN = "time left unknown (splits)"


class Progress:
    """The bar of a run over its work (``progress(done, total, member_fraction, work,
    known)`` of the solvers), shown once the run passes ``delay`` s. The solvers report
    the share of work done, not of simulated time, and the remaining time is measured on
    it (:class:`dvf.cli.progress.Bar`); where the share is a guess (``known=False``) the
    bar says that the time left is not known instead."""

    def __init__(self, members, delay=2.0, label="simulating"):
        self.members = members
        self.delay = 0.0 if os.environ.get("DVF_PROGRESS_LOG") else delay  # measured: at once
        self.start = time.perf_counter()
        self.bar = Bar(label, item=lambda: None if self.bar.known else UNKNOWN)

    def __call__(self, done, total, member_fraction, work, known=True):
        self.bar.known = known
        frac = (done + min(max(member_fraction, 0.0), 1.0)) / total
        if self.bar.bar is None:
            self.bar.eta.add(1000 * frac)  # measured from the start, shown after delay
            if time.perf_counter() - self.start < self.delay:
                return
        self.bar.to(1000 * frac)

    def close(self, finished=True):
        """End the bar: at 100% when the run ``finished``, where it stood otherwise."""
        self.bar.close(finished)


#: what Ctrl-C outside a sweep's tasks says: every output is written whole or not at all
INTERRUPTED = "dvf: interrupted; nothing half-written (rerun the same command)"


#: :func:`exit_now` looks for children at most this many times, until a look after the
#: first finds none new
KILL_LOOKS = 5


def exit_now(code, line=None):
    """End this process at once (Ctrl-C): this process's children (a local cluster's
    workers) killed, then ``line`` on stderr, no teardown (dask's would print and take
    seconds); what is on disk is whole (atomic writes, a journal whose torn end is cut
    off). This process's other threads still run meanwhile: a Ctrl-C during the
    cluster's start lands while one of them starts workers (and starts again what is
    killed, as multiprocessing's resource tracker), and a worker started just before the
    exit cannot read its start from this process and prints a traceback under the
    line. So standard output and error first go to /dev/null (inherited by whatever
    starts from then on, and taking whatever this process still prints), the children
    are looked for again until a look after the first finds none new, and the line goes
    to the error stream as it was."""
    import logging

    logging.disable(logging.CRITICAL)
    err = None
    try:
        sys.stderr.flush()
        sys.stdout.flush()
        err = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
    except (OSError, ValueError):
        pass
    try:
        import psutil

        me = psutil.Process()
        killed = set()
        for look in range(KILL_LOOKS):
            new = [c for c in me.children(recursive=True) if c.pid not in killed]
            if not new and look > 0:
                break
            for child in new:
                killed.add(child.pid)
                try:
                    child.kill()
                except psutil.Error:
                    pass
    finally:
        if line:
            try:
                os.write(err if err is not None else 2, (line + "\n").encode())
            except OSError:
                pass
        os._exit(code)


def info(quiet):
    """The echo of information lines (on stderr), or one that drops them with -q."""
    return (lambda s: None) if quiet else (lambda s: click.echo(s, err=True))


class RunBar:
    """The bar of a sweep: ``progress(done, total)`` over points or runs, or ``progress(done,
    total, share)`` where it measures the share of the work done (its remaining time then
    holds across grid points of very different cost) and shows the runs. The first call
    is what was done before (a resumed sweep's tasks): shown, not timed."""

    def __init__(self, label, unit="runs", quiet=False):
        self.label = label
        self.unit = unit
        self.quiet = quiet
        self.bar = None
        self.done = 0

    def __call__(self, done, total, share=None):
        if self.quiet:
            return
        self.done = done
        if self.bar is None:
            self.bar = Bar(f"{self.label} ({total} {self.unit})", length=total if share is None
                           else 1000, show_pos=share is None,
                           item=None if share is None else lambda: f"{self.done}/{total} {self.unit}")
            self.bar.begin(done if share is None else round(1000 * share))
            return
        self.bar.to(done if share is None else round(1000 * share))

    def note(self, line):
        """Say ``line`` (a phase of the run) on its own line: below the bar once it shows,
        which then ends where it stood."""
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.close(finished=False)
        click.echo(line, err=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.close(finished=exc[0] is None)
