"""The exclusive lock a sweep holds on its output folder."""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path as FilePath

from forceinv.errors import SweepError

LOCK_NAME = ".forceinv-sweep.lock"
"""The lock file a running sweep holds in its output folder (it contains the holder's PID)."""


@contextlib.contextmanager
def folder_lock(out: FilePath):
    """Hold an exclusive lock on the output folder ``out`` for the duration of a sweep.

    A second sweep on the same folder fails at once with :class:`SweepError`
    naming the holder's PID.  The lock is an ``flock`` on ``LOCK_NAME``: the
    operating system releases it when the holder exits, even after a kill.
    """
    path = out / LOCK_NAME
    handle = open(path, "a+")
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            raise SweepError(f"{out} is in use by another forceinv sweep (PID {holder}); wait "
                             "for it to finish or choose another --out") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        yield
    finally:
        handle.close()


__all__ = ["LOCK_NAME", "folder_lock"]
