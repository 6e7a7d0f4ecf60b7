"""The error every hardware protocol parser raises for bytes it cannot accept."""

from __future__ import annotations

from forceinv.errors import ForceinvError

__all__ = ["ProtocolError"]


class ProtocolError(ForceinvError, ValueError):
    """Bytes or a line that break a protocol: wrong length, header, checksum, tag or field.

    The message says which check failed.  It is a :class:`ValueError` (and a
    :class:`~forceinv.errors.ForceinvError`), so the command line reports it as a user error.
    """
