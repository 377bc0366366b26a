"""Progress that tells the truth: click's bar, with a remaining time measured on this
run's own work, and the phases around it (compiling, starting, writing) said in words.

click's bar estimates the time left from the mean rate since it began, counting what
it was started at as done in that time: a resumed sweep (its finished tasks shown at
once) and a sweep whose workers start and load their kernels before the first result
both get an estimate that is far off. :class:`Eta` measures from the first advance of
the bar on (so neither resumed work nor start-up is in it): the cost of the work now,
over the latest quarter of the time measured (:data:`SPAN`; at least :data:`WINDOW` s),
and how that cost changes with the work done, taken to follow a power of it, whose
exponent comes from how the time so far splits between the first and second half of the
work, carried forward damped halfway to an even cost (:data:`DAMPING`: a fall seen so
far flattens out as a run nears its floor of cost, as a mu(I) channel's does once its
plugs have grown). A run whose cost falls as it goes (a mu(I) channel whose first
twentieth can take a third of its time) then is not held to its present cost, nor a
run of even cost to anything but that.

With the environment variable ``DVF_PROGRESS_LOG`` set to a file name, every update
appends ``time fraction eta`` to it (``time.time()``; eta ``nan`` while unknown) and the
end of the bar appends ``time end``: ``scripts/progress_eta.py`` measures the estimates
against the time that followed from these.
"""

import bisect
import math
import os
import sys
import time

import click

#: the shortest span of recent progress the rate is measured over (s), and the share of
#: the time measured so far that the rate is taken over (a second and a half, so that a
#: slow half second of the machine or the work moves a first estimate little)
WINDOW, SPAN = 1.5, 0.25
#: the range allowed the exponent of the time taken against the work done (1: an even
#: cost; below, a cost that falls as the work goes on, above, one that rises), so that a
#: burst of results or a stall does not make the estimate run away
EXPONENT = (0.2, 2.0)
#: the share of the measured exponent's distance from 1 (an even cost) carried forward
DAMPING = 0.5


class Eta:
    """Time left from this run's own progress (positions in any unit) since its first
    advance: the cost of a unit of work over the latest :data:`SPAN` of the time
    measured (at least :data:`WINDOW` s), known once that much is measured, carried
    forward as a power of the work done.

    If the time taken for work ``x`` is ``T(x) = B x^b``, the cost of a unit is
    ``c(x) = b T(x) / x`` and the time left to ``L`` is ``c(x) x ((L / x)^b - 1) / b``.
    ``b`` is measured as ``log2(T(x) / T(x / 2))`` (clipped to :data:`EXPONENT`), ``c``
    is the latest rate, and the estimate uses ``e = 1 + DAMPING (b - 1)`` for ``b``:
    between the latest rate times the work left (``e = 1``, the estimate for an even
    cost) and the power law's own time left."""

    def __init__(self):
        self.times, self.positions = [], []  # every advance
        self.lo = 0  # the first advance of the latest span
        self.start = None

    def add(self, pos, now=None):
        """Progress ``pos`` reached at ``now`` (the first call only starts the clock)."""
        now = time.monotonic() if now is None else now
        if self.start is None:
            self.start = now
        self.times.append(now)
        self.positions.append(float(pos))
        span = max(WINDOW, SPAN * (now - self.start))
        while len(self.times) - self.lo > 2 and self.times[self.lo + 1] <= now - span:
            self.lo += 1

    def window(self):
        """The first and last advance of the latest span, ``(time, position)`` each."""
        return ((self.times[self.lo], self.positions[self.lo]),
                (self.times[-1], self.positions[-1]))

    def _time_at(self, pos):
        """When the work first reached ``pos`` (linear between advances)."""
        i = bisect.bisect_left(self.positions, pos)
        if i == 0:
            return self.times[0]
        p0, p1 = self.positions[i - 1], self.positions[i]
        t0, t1 = self.times[i - 1], self.times[i]
        return t0 + (t1 - t0) * (pos - p0) / (p1 - p0)

    def remaining(self, pos, length):
        """Seconds to reach ``length`` from ``pos``, or None while no rate is measured."""
        if len(self.times) < 2:
            return None
        (t0, p0), (t1, p1) = self.window()
        if t1 - t0 < WINDOW or p1 <= p0:  # too little measured yet (a burst of results)
            return None
        cost = (t1 - t0) / (p1 - p0)
        first = self.positions[0]
        done, total = max(pos, p1) - first, length - first
        if total <= done:
            return 0.0
        taken, half = t1 - self.start, self._time_at(first + done / 2) - self.start
        lo, hi = EXPONENT
        b = hi if half <= taken * 2.0 ** -hi else min(max(math.log2(taken / half), lo), hi)
        e = 1.0 + DAMPING * (b - 1.0)
        return cost * done * ((total / done) ** e - 1.0) / e


class Bar:
    """A click progress bar of ``length`` steps whose remaining time is :class:`Eta`'s.

    ``begin(at)`` shows it at ``at`` (work done before this run: shown, not timed);
    ``to(pos)`` moves it; ``close()`` ends it. ``item`` (a function of nothing) gives
    the text after the bar. While ``known`` is False (the position is a guess that the
    work may outrun) it shows no remaining time."""

    def __init__(self, label, length=1000, item=None, show_pos=False):
        self.label, self.length, self.item, self.show_pos = label, length, item, show_pos
        self.bar = None
        self.pos = 0
        self.eta = Eta()
        self.known = True
        self.log = os.environ.get("DVF_PROGRESS_LOG")

    def begin(self, at=0):
        if self.bar is not None:
            return
        self.bar = click.progressbar(length=self.length, label=self.label, file=sys.stderr,
                                     show_eta=True, show_percent=True, show_pos=self.show_pos,
                                     item_show_func=(lambda _: self.item()) if self.item
                                     else None)
        self.bar.make_step = self._make_step  # the remaining time is measured here
        self.bar.__enter__()
        self.to(at, timed=False)

    def _make_step(self, n_steps):
        bar = self.bar
        bar.pos += n_steps
        if bar.pos >= bar.length:
            bar.finished = True
        left = self.eta.remaining(bar.pos, bar.length) if self.known else None
        bar.eta_known = left is not None
        bar.avg = [] if left is None else [left / max(bar.length - bar.pos, 1)]
        if self.log:
            with open(self.log, "a") as f:
                f.write(f"{time.time():.3f} {bar.pos / bar.length:.6f} "
                        f"{math.nan if left is None else left:.3f}\n")

    def to(self, pos, timed=True):
        """Move to ``pos`` (never back); ``timed=False``: work not done by this run."""
        self.begin()
        pos = int(min(max(pos, self.pos), self.length))
        if timed:
            self.eta.add(pos)
        self.bar.update(pos - self.pos, current_item=pos)
        self.pos = pos

    def close(self, finished=True):
        """End the bar: at its end when the work ``finished``, where it stood otherwise."""
        if self.bar is None:
            return
        if finished and self.pos < self.length:
            self.to(self.length)
        self.bar.__exit__(None, None, None)
        self.bar = None
        if self.log:
            with open(self.log, "a") as f:
                f.write(f"{time.time():.3f} end\n")


def compiling_note(solvers):
    """What to say before the first use of ``solvers`` (names) whose kernels are not in
    the cache yet (None when every one is): the run compiles them once."""
    from ..solvers import SOLVERS

    cold = [name for name in dict.fromkeys(solvers) if not SOLVERS[name].kernels_ready()]
    if not cold:
        return None
    what = " and ".join(SOLVERS[name].description for name in cold)
    return (f"dvf: compiling the kernels of {what} once (about a minute; later runs load "
            "them from the cache)")
