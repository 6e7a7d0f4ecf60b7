"""Progress of long jobs on stderr: one updating line on a terminal, plain lines in a log.

Every long command (``run``, sweeps, ``bench solvers``, ``calibrate``) reports
through :class:`Progress`.  On a terminal it draws one ``tqdm`` line that
updates in place (done / total, rate, ETA); when stderr is not a terminal (a
CI log, a file) it prints a plain line at most every ``interval`` seconds and
one at the end, so logs stay readable.  :func:`set_quiet` (the command line's
``--quiet``) silences all of it; results and errors are not progress and are
never silenced.
"""

from __future__ import annotations

import math
import sys
import time

__all__ = ["PLAIN_INTERVAL", "Progress", "format_duration", "is_quiet", "set_quiet"]

_QUIET = False

PLAIN_INTERVAL = 10.0
"""Seconds between plain progress lines when stderr is not a terminal."""


def set_quiet(quiet: bool) -> None:
    """Silence (``True``) or restore (``False``) every progress report of this process."""
    global _QUIET
    _QUIET = bool(quiet)


def is_quiet() -> bool:
    """Whether progress reports are silenced."""
    return _QUIET


def format_duration(seconds: float) -> str:
    """``seconds`` as ``1h02m``, ``3m07s`` or ``12s`` (``?`` when unknown)."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    if seconds >= 60:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds}s"


class Progress:
    """Progress of one job of ``total`` units (runs, demands, simulated seconds, ...).

    Use as a context manager, or call :meth:`close` at the end::

        with Progress(len(specs), "fidelity sweep", unit="run") as bar:
            for spec in specs:
                ...
                bar.update(1, note=spec.name)

    Parameters
    ----------
    total : float
        The amount of work (a count, or a float such as simulated seconds).
    label : str
        What is progressing, shown at the start of the line.
    unit : str, default "it"
        The unit of ``total`` (``"run"``, ``"s"``, ``"demand"``).
    stream : file-like or None, default None
        Where to write (default ``sys.stderr``).
    interval : float, default PLAIN_INTERVAL
        Seconds between plain lines when ``stream`` is not a terminal.
    initial : float, default 0
        Work already done (a resumed sweep), excluded from the rate and ETA.
    """

    def __init__(self, total: float, label: str, *, unit: str = "it", stream=None,
                 interval: float = PLAIN_INTERVAL, initial: float = 0.0) -> None:
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.done = float(initial)
        self._initial = float(initial)
        self._stream = stream if stream is not None else sys.stderr
        self._interval = float(interval)
        self._start = time.monotonic()
        self._last_line = -math.inf
        self._closed = False
        self._bar = None
        self._written_at = None  # the ``done`` of the last plain line
        self.enabled = not _QUIET
        if self.enabled and _is_terminal(self._stream):
            try:
                from tqdm import tqdm
            except ImportError:  # pragma: no cover - tqdm is a dependency
                tqdm = None
            if tqdm is not None:
                integer = float(total).is_integer() and float(initial).is_integer()
                self._bar = tqdm(total=int(total) if integer else self.total, desc=label,
                                 unit=unit, initial=int(initial) if integer else self.done,
                                 file=self._stream, dynamic_ncols=True, leave=True,
                                 bar_format=None if integer else
                                 "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} "
                                 "{unit} [{elapsed}<{remaining}]")

    # ------------------------------------------------------------------ reporting
    def update(self, amount: float = 1.0, *, note: str = "") -> None:
        """Add ``amount`` of finished work; ``note`` (e.g. the last run's name) is shown."""
        self.set(self.done + amount, note=note)

    def set(self, done: float, *, note: str = "") -> None:
        """Set the finished work to ``done`` (for time-based jobs such as a simulation)."""
        delta = done - self.done
        self.done = float(done)
        if not self.enabled or self._closed:
            return
        if self._bar is not None:
            if note:
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(int(delta) if float(delta).is_integer() and isinstance(
                self._bar.total, int) else delta)
            return
        now = time.monotonic()
        if now - self._last_line >= self._interval:
            self._last_line = now
            self._write(note)

    def eta(self) -> float:
        """Estimated seconds to finish from the rate so far (NaN before any work)."""
        elapsed = time.monotonic() - self._start
        fresh = self.done - self._initial
        if fresh <= 0 or elapsed <= 0:
            return math.nan
        return max(self.total - self.done, 0.0) * elapsed / fresh

    def rate(self) -> float:
        """Units per second so far (NaN before any work)."""
        elapsed = time.monotonic() - self._start
        fresh = self.done - self._initial
        return fresh / elapsed if fresh > 0 and elapsed > 0 else math.nan

    def line(self, note: str = "") -> str:
        """The plain progress line: label, done / total, rate and ETA."""
        if float(self.total).is_integer() and float(self.done).is_integer():
            count = f"{int(self.done)}/{int(self.total)} {self.unit}"
        else:
            count = f"{self.done:.1f}/{self.total:.1f} {self.unit}"
        percent = 100.0 * self.done / self.total if self.total > 0 else 100.0
        rate = self.rate()
        rate_text = f"{rate:.3g} {self.unit}/s" if math.isfinite(rate) else "- /s"
        text = (f"{self.label}: {count} ({percent:.0f} %), {rate_text}, "
                f"elapsed {format_duration(time.monotonic() - self._start)}, "
                f"ETA {format_duration(self.eta())}")
        return f"{text} - {note}" if note else text

    def _write(self, note: str = "") -> None:
        self._written_at = self.done
        try:
            print(self.line(note), file=self._stream, flush=True)
        except (OSError, ValueError):  # a closed stream must not stop the job
            self.enabled = False

    def close(self) -> None:
        """Finish the report (a final plain line when not on a terminal)."""
        if self._closed:
            return
        self._closed = True
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
        elif self._written_at != self.done:  # the last line already says where it ended
            self._write()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
