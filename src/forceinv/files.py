"""Output files that are either complete or absent, and output folders that can be written.

Every result file the package writes (trajectories, metrics, summaries,
tables, reports) goes through :func:`atomic_write`: the data is written to a
uniquely named temporary file in the destination folder, flushed to disk and
renamed over the destination only when complete.  A failure part way (a full
disk, a kill) leaves the previous file, or none, and never a truncated one;
two processes writing the same name never share a temporary file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write", "atomic_write_text", "check_writable_folder"]


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", **open_options):
    """Open a temporary file beside ``path`` for writing; rename it to ``path`` on success.

    Parameters
    ----------
    path : str or pathlib.Path
        The destination (its folder is created if missing).
    mode : str, default "w"
        ``"w"`` (text) or ``"wb"`` (binary).
    **open_options
        Passed to :func:`open` (``newline=""``, ``encoding=...``).

    Yields
    ------
    file object
        The open temporary file; the rename happens when the ``with`` block
        ends without an exception, after a flush and ``fsync``.  On an
        exception the temporary file is removed and the exception propagates.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp",
                                             dir=path.parent)
    try:
        # mkstemp makes the file private (0600); a result file gets what open() would give
        os.chmod(descriptor, 0o666 & ~_umask())
        with os.fdopen(descriptor, mode, **open_options) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise


def _umask() -> int:
    """The process's file-creation mask (from /proc where it is readable, which changes
    nothing; otherwise by setting it and restoring it at once)."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`); returns the path."""
    with atomic_write(path, "w", encoding="utf-8") as handle:
        handle.write(text)
    return Path(path)


def check_writable_folder(folder) -> Path:
    """Check that files can be written in ``folder`` (or that it can be created).

    Nothing is created: an existing folder is tested with a temporary file, a
    missing one by its nearest existing parent's permissions.  Raises OSError
    naming the folder, so a command fails before it computes anything it
    could not save.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"output folder {folder} is an existing file")
    if folder.is_dir():
        try:
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError as exc:
            raise PermissionError(
                f"cannot write in output folder {folder}: {exc.strerror}") from None
        return folder
    parent = folder.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise NotADirectoryError(f"cannot create output folder {folder}: {parent} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot create output folder {folder}: {parent} is not writable")
    return folder
