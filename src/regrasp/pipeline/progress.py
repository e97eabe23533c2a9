"""Progress of a long loop: a line in the job's log every few seconds, a bar on a terminal.

A long job (a graph of many contacts, the slides of a large graph) reports how far it
is: the share done, the rate and the time left. In a log (a file, or a pipe) that is
one line every :data:`EVERY` seconds::

    graph: 42.0 % (8.49 M of 20.2 M subsets), 1.31 M/s, 8.9 s left

On a terminal it is one bar, redrawn in place. The core functions take a callback
``progress(done, total)`` and know nothing of either; the stages and the command line
pass :meth:`Progress.update`.
"""

import sys
import time

#: Seconds between two lines in a log.
EVERY = 5.0
#: Seconds between two redraws of a terminal bar.
REDRAW = 0.2


def _count(x):
    x = float(x)
    for div, suffix in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if abs(x) >= div:
            return f"{x / div:.3g}{suffix}"
    return f"{x:.0f}"


def _seconds(s):
    if s < 90:
        return f"{s:.1f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


class Progress:
    """Reports ``done`` of ``total`` (``unit``) under ``label`` to ``stream``.

    Parameters
    ----------
    stream : file, optional
        ``sys.stderr`` (the job's log inside the workflow) by default; a bar when it
        is a terminal, else lines.
    every : float
        Seconds between lines (:data:`EVERY`).
    clock : callable
        Seconds (``time.monotonic``); the tests pass their own.
    """

    def __init__(self, label, total, unit="", stream=None, every=EVERY, clock=time.monotonic):
        self.label, self.total, self.unit = label, max(int(total), 0), unit
        self.stream = stream if stream is not None else sys.stderr
        self.every, self.clock = float(every), clock
        self.bar = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = self.clock()
        self.last = self.start
        self.done = 0
        self.lines = 0

    def line(self, done):
        """The text of one report at ``done``."""
        now = self.clock() - self.start
        share = done / self.total if self.total else 1.0
        rate = done / now if now > 0 else 0.0
        left = (self.total - done) / rate if rate > 0 else float("inf")
        unit = f" {self.unit}" if self.unit else ""
        eta = _seconds(left) + " left" if left != float("inf") else "time left unknown"
        return (f"{self.label}: {100 * share:.1f} % ({_count(done)} of {_count(self.total)}"
                f"{unit}), {_count(rate)}/s, {eta}")

    def update(self, done, total=None):
        """Record ``done`` (absolute); report when it is time. ``total`` may change."""
        if total is not None:
            self.total = max(int(total), 0)
        self.done = int(done)
        now = self.clock()
        if now - self.last < (REDRAW if self.bar else self.every):
            return
        self.last = now
        self._write()

    def _write(self, end=False):
        text = self.line(self.done)
        if self.bar:
            share = self.done / self.total if self.total else 1.0
            filled = int(round(30 * min(share, 1.0)))
            text = f"\r[{'#' * filled}{'.' * (30 - filled)}] {text}\033[K" + ("\n" if end
                                                                             else "")
        else:
            text += "\n"
        self.stream.write(text)
        self.stream.flush()
        self.lines += 1

    def close(self):
        """The final report (always written), with the total time."""
        self.done = self.total if self.done < self.total else self.done
        self._write(end=True)
        if not self.bar:
            self.stream.write(f"{self.label}: done in {_seconds(self.clock() - self.start)}\n")
            self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if exc[0] is None:
            self.close()
