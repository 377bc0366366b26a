"""What every ``dvf`` command shares: error exits, the history line, output checks, the
progress bar, the exit on Ctrl-C and the ``-q`` and ``--overwrite`` options."""

import os
import shlex
import sys
import time

import click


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
    from ..outputs import check_path

    return check_path(path, option, inputs)


OVERWRITE = click.option("--overwrite", is_flag=True,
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


def info(quiet):
    """The echo of information lines (on stderr), or one that drops them with -q."""
    return (lambda s: None) if quiet else (lambda s: click.echo(s, err=True))


class RunBar:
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
