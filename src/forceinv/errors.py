"""The exceptions forceinv raises for problems a user can act on.

Every user error (an impossible parameter, a malformed track file, an unknown
name, a non-finite state) is a :class:`ForceinvError`; the ones about a bad
value also subclass :class:`ValueError`, so ``except ValueError`` keeps
working.  The command line catches :class:`ForceinvError` (and only it, plus
OS errors), prints one ``forceinv: error: ...`` line and exits with status 2;
anything else is a programming error, reported as one
``forceinv: internal error: ...`` line with exit status 3 (``FORCEINV_DEBUG=1``
keeps its traceback).
"""

from __future__ import annotations

__all__ = ["CommandError", "ContractError", "ForceinvError", "ModelInputError", "ObservationError",
           "OptionError", "ParameterError", "PathError", "SimulationError", "SolverError",
           "SweepError"]


class ForceinvError(Exception):
    """Base class of every error forceinv raises for a user's mistake."""


class ParameterError(ForceinvError, ValueError):
    """An invalid vehicle/tire parameter, preset name or parameter file."""


class OptionError(ForceinvError, ValueError):
    """An unknown, ill-typed or out-of-range option of a controller, solver or command."""


class PathError(ForceinvError, ValueError):
    """A malformed path or track file, or an unknown path name."""


class SolverError(ForceinvError, ValueError):
    """Bad input to the inverse solver: an unknown method or option, a non-finite or
    malformed state, target or warm start."""


class ObservationError(ForceinvError, ValueError):
    """A controller was given a non-finite or malformed observation."""


class CommandError(ForceinvError, ValueError):
    """A plant was given a non-finite or malformed command."""


class ModelInputError(ForceinvError, ValueError):
    """A model function (``forceinv.vehicle.<model>.derivatives``, ...) was given a state or
    command of the wrong length, or a non-finite one."""


class SimulationError(ForceinvError, FloatingPointError):
    """A simulation's state left the finite numbers (it blew up): the integration step is too
    long for the model's fastest mode, or the parameters are implausible."""


class ContractError(ForceinvError, RuntimeError):
    """An object was used out of order (e.g. ``step()`` before ``reset()``)."""


class SweepError(ForceinvError, RuntimeError):
    """A sweep stopped before its end (an environment failure such as a full disk, a signal,
    or its output folder held by another sweep); the finished runs stay in ``metrics.csv``."""
