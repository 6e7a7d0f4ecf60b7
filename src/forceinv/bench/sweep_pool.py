"""Process-pool hygiene for sweeps: workers that die with their parent, signals that
stop the sweep, and a pool shut down with its workers."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor

PARENT_POLL = 1.0
"""How often [s] a pool worker checks that the sweep that started it is still alive."""


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(PARENT_POLL)
        if os.getppid() != parent:
            os._exit(1)


def worker_init() -> None:
    """Pool workers exit when their parent does: SIGTERM from the kernel on Linux
    (``PR_SET_PDEATHSIG``), and a thread that notices the parent gone on any system."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what a Ctrl-C means
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()


@contextlib.contextmanager
def stop_on_signals():
    """SIGTERM (and SIGINT) in the sweep's main thread raise :class:`Stopped`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(number, frame):
        raise Stopped(signal.Signals(number).name)

    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


class Stopped(BaseException):
    """Raised by the signal handler of :func:`stop_on_signals` (not an Exception, so no
    ``except Exception`` in a run swallows it)."""


def terminate(pool: ProcessPoolExecutor) -> None:
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=5.0)
            if process.is_alive():
                process.kill()


__all__ = ["PARENT_POLL", "Stopped", "stop_on_signals", "terminate", "worker_init"]
