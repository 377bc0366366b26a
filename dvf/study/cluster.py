"""The dask side of a sweep: the local cluster, Ctrl-C during its start, and waiting on
workers that may leave.

:func:`local_cluster` starts dask's ``LocalCluster`` (processes, one thread each
by default) while a watcher catches the terminal's Ctrl-C; :func:`gather` and
:class:`WorkerWatch` turn "no worker for a while" into a message and an
:class:`~dvf.errors.InputError` instead of a wait without end.
"""

import os


def gather(client, futures, timeout=None):
    """The results of finished ``futures``; with ``timeout``, each waited for at most that
    long (a worker that left with a result makes the scheduler recompute it, which with
    no workers would never end), else TimeoutError."""
    if timeout is None:
        return client.gather(futures)
    return [fut.result(timeout=timeout) for fut in futures]


class WorkerWatch:
    """While a sweep waits on a scheduler's workers: if none is left, say so (``echo``)
    and wait ``timeout`` s for one; then give up on the tasks (``running`` cleared, so the
    loop over them ends) and mark the watch ``lost``."""

    def __init__(self, client, running, timeout, echo):
        import threading

        self.client, self.running, self.timeout, self.echo = client, running, timeout, echo
        self.lost, self.stop = False, threading.Event()
        self.thread = threading.Thread(target=self._watch, daemon=True)
        self.thread.start()

    def _workers(self):
        try:
            return len(self.client.scheduler_info().get("workers", {}))
        except Exception:  # the scheduler itself gone: no workers either
            return 0

    def _watch(self):
        import time

        since = None
        while not self.stop.wait(1.0):
            if self._workers():
                since = None
                continue
            if since is None:
                since = time.monotonic()
                if self.echo is not None:
                    self.echo(f"dvf: the scheduler has no workers; waiting up to "
                              f"{self.timeout:g} s for one to join")
            elif time.monotonic() - since > self.timeout:
                self.lost = True
                self.running.clear()
                return

    def close(self):
        self.stop.set()


def local_cluster(workers, threads_per_worker=1):
    """A local dask cluster of worker processes whose scheduler, workers and dashboard
    listen on 127.0.0.1 only (nothing on this machine's other interfaces), and which
    leave Ctrl-C to this process."""
    import threading

    from dask.distributed import LocalCluster

    def start():
        return LocalCluster(n_workers=workers, threads_per_worker=threads_per_worker,
                            processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0")

    if threading.current_thread() is not threading.main_thread():
        return start()
    with _ctrl_c_deferred():
        cluster = start()
    return cluster


class _ctrl_c_deferred:
    """Ctrl-C ignored here while the cluster starts, so that the worker processes inherit
    the disposition (Ctrl-C then reaches this process alone, which ends them), yet not
    lost: a watcher process in the same process group catches the terminal's SIGINT and
    tells this one (SIGUSR1), which raises KeyboardInterrupt at once, the cluster's start
    abandoned (on a loaded machine the start takes seconds; the command line's handler
    ends the workers already started)."""

    def __enter__(self):
        import signal

        self.seen = False
        self.old_usr1 = signal.signal(signal.SIGUSR1, self._seen)
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:  # the watcher: wait for SIGINT, or for the parent to go
            try:
                signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
                while os.getppid() == parent:
                    got = signal.sigtimedwait({signal.SIGINT, signal.SIGTERM}, 0.2)
                    if got is not None:
                        if got.si_signo == signal.SIGINT:
                            os.kill(parent, signal.SIGUSR1)
                        break
            finally:
                os._exit(0)
        self.watcher = pid
        self.old_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
        return self

    def _seen(self, *args):
        self.seen = True
        raise KeyboardInterrupt  # at once: the cluster's start is abandoned, not awaited

    def __exit__(self, *exc):
        import signal

        signal.signal(signal.SIGINT, self.old_int)
        try:
            os.kill(self.watcher, signal.SIGTERM)
            os.waitpid(self.watcher, 0)
        except (ProcessLookupError, ChildProcessError):
            pass
        signal.signal(signal.SIGUSR1, self.old_usr1)
        if self.seen and exc[0] is None:
            raise KeyboardInterrupt
