"""What an inverse solve returns: :class:`InverseResult` (one demand) and
:class:`BatchResult` (many), both thin views of the compiled solver's output.

The kernel (:mod:`.kernel`) writes ``N_OUT`` numbers per demand (layout
``O_*``); the result objects read their fields from that vector when asked
for, so building one costs one object and no copying.  ``reason`` codes are
indices into :data:`REASONS` (see :mod:`.solver` for their meaning).
"""

from __future__ import annotations

import numpy as np

from forceinv.inverse.jacobian import ELLIPSE_TOLERANCE

REASONS = ("converged", "saturated", "unreachable", "low_speed", "iteration_limit", "singular",
           "stalled")
"""Reason names by code (:mod:`.solver` explains them). New reasons are appended, so a code
keeps its number and its name."""
(R_CONVERGED, R_SATURATED, R_UNREACHABLE, R_LOW_SPEED, R_ITERATION_LIMIT,
 R_SINGULAR, R_STALLED) = range(7)

SATURATION_USAGE = 0.95
"""A solve that stops making progress inside the input box is "saturated" when its best
point's friction usage (the largest axle's sqrt(F_x^2 + F_y^2) / (mu F_z)) is at least
this, "stalled" below it (the tires are not at their force limit: the residual is a
compromise between channels, or a stop of the update rule)."""

RESIDUAL_CAP = 1e300
"""Stands in for a residual channel, a norm or a friction usage that is not finite, so a
result holds no NaN or infinity."""

# Output layout of one solve (kernel.solve_state).
(O_FORCE, O_STEER, O_NORM, O_ITER, O_REASON, O_USAGE, O_VIOLATIONS, O_RES0, O_RES1, O_RES2,
 O_ON_FORCE_BOUND, O_ON_STEER_BOUND, O_FORCE_OK, O_STEER_OK) = range(14)
N_OUT = 14

_ELLIPSE_LIMIT = 1.0 + ELLIPSE_TOLERANCE
_REASON_NAMES = np.array(REASONS)


class InverseResult:
    """Outcome of one inverse solve (:mod:`.solver` explains ``reason``).

    ``u`` = [F_in (N), road-wheel steer (rad)].  ``residual`` is
    the unweighted eq. (80) residual y_hat(u) - y* at ``u``;
    ``residual_norm`` its weighted norm sqrt(sum w_i rho_i^2) [m/s^2]
    (computed without overflow; a channel that is not finite reads
    +-:data:`RESIDUAL_CAP`).
    Feasibility flags (sec. 5.2 (a)-(c) and Table 4): ``residual_ok``
    (norm <= tol), ``force_ok`` (|F_in| <= mu m g), ``steer_ok``
    (|delta| <= steer_max), ``friction_ellipse_ok`` (every axle's
    sqrt(F_x^2 + F_y^2) <= mu F_z at ``u``, relative slack 1e-6).
    ``friction_usage`` is the largest axle ratio sqrt(F_x^2 + F_y^2)/(mu F_z)
    at ``u``; ``ellipse_violations`` counts the accepted iterates (the start
    point included) that violated the ellipse.

    The result wraps the compiled solver's output vector (layout ``O_*``):
    building it costs one object, and each field is a read-only property
    read from that vector when asked for (``u`` and ``residual`` are views
    of it; copy them before changing them).
    """

    __slots__ = ("_out", "_tol", "_method", "_code")

    def __init__(self, out, tol: float, method: str):
        values = np.array(out, dtype=float).ravel()
        if values.shape != (N_OUT,):
            raise ValueError(f"an InverseResult wraps the {N_OUT} solver outputs, "
                             f"got shape {values.shape}")
        if not 0.0 <= values[O_REASON] < len(REASONS):
            raise ValueError(f"an InverseResult needs a reason code in 0..{len(REASONS) - 1}, "
                             f"got {values[O_REASON]!r}")
        code = int(values[O_REASON])
        self._out = values
        self._tol = float(tol)
        self._method = method
        self._code = code  # the reason code, as the kernel returned it

    @property
    def method(self) -> str:
        return self._method

    @property
    def u(self) -> np.ndarray:
        """[F_in, delta]: a view of this result's output vector (copy it to modify it)."""
        return self._out[:2]

    @property
    def drive_force(self) -> float:
        return self._out.item(O_FORCE)

    @property
    def steer(self) -> float:
        return self._out.item(O_STEER)

    @property
    def residual(self) -> np.ndarray:
        """The unweighted residual (3 values): a view of this result's output vector."""
        return self._out[O_RES0:O_RES2 + 1]

    @property
    def residual_norm(self) -> float:
        return self._out.item(O_NORM)

    @property
    def iterations(self) -> int:
        return int(self._out.item(O_ITER))

    @property
    def reason(self) -> str:
        return REASONS[self._code]

    @property
    def converged(self) -> bool:
        return self._code == R_CONVERGED

    @property
    def residual_ok(self) -> bool:
        return self._out.item(O_NORM) <= self._tol

    @property
    def force_ok(self) -> bool:
        return self._out.item(O_FORCE_OK) > 0.5

    @property
    def steer_ok(self) -> bool:
        return self._out.item(O_STEER_OK) > 0.5

    @property
    def friction_usage(self) -> float:
        return self._out.item(O_USAGE)

    @property
    def friction_ellipse_ok(self) -> bool:
        return self._out.item(O_USAGE) <= _ELLIPSE_LIMIT

    @property
    def ellipse_violations(self) -> int:
        return int(self._out.item(O_VIOLATIONS))

    @property
    def feasible(self) -> bool:
        """All four checks hold: the inputs realise the demand within the limits."""
        return (self.residual_ok and self.force_ok and self.steer_ok
                and self.friction_ellipse_ok)

    def with_steer(self, steer: float) -> InverseResult:
        """A copy whose steer is ``steer`` (e.g. limited by :mod:`.peak_guard`).

        Every other field (the residual, the reason, the feasibility flags)
        still describes the solver's own point: the copy reports why the
        solve could not meet its demand, not how well the new steer meets it.
        """
        out = self._out.copy()
        out[O_STEER] = steer
        return InverseResult(out, self._tol, self._method)

    def as_dict(self) -> dict:
        """Every field as plain Python values (``u`` and ``residual`` as lists)."""
        return {"u": self.u.tolist(), "residual_norm": self.residual_norm,
                "iterations": self.iterations, "converged": self.converged,
                "reason": self.reason, "residual_ok": self.residual_ok,
                "force_ok": self.force_ok, "steer_ok": self.steer_ok,
                "friction_ellipse_ok": self.friction_ellipse_ok,
                "friction_usage": self.friction_usage,
                "ellipse_violations": self.ellipse_violations,
                "residual": self.residual.tolist(), "method": self.method}

    def __repr__(self) -> str:
        force, steer = self._out[:2].tolist()
        return (f"InverseResult(u=[{force:.6g}, {steer:.6g}], reason={self.reason!r}, "
                f"residual_norm={self.residual_norm:.3g}, iterations={self.iterations}, "
                f"feasible={self.feasible}, method={self.method!r})")


_new = object.__new__


def wrap_result(out: np.ndarray, tol: float, method: str) -> InverseResult:
    """Wrap the kernel output (a fresh array owned by this call) without copying it."""
    result = _new(InverseResult)
    result._out = out
    result._tol = tol
    result._method = method
    result._code = int(out.item(O_REASON))
    return result


class BatchResult:
    """Outcome of :meth:`~forceinv.inverse.Solver.solve_batch`: one row per demand.

    Every field of :class:`InverseResult` as an array over the demands
    (``u`` (n, 2), ``residual`` (n, 3), ``residual_norm``, ``iterations``,
    ``reason_codes`` (indices into :data:`REASONS`) and ``reasons`` (their
    names), ``converged``, ``residual_ok``, ``force_ok``, ``steer_ok``,
    ``friction_usage``, ``friction_ellipse_ok``, ``ellipse_violations``,
    ``feasible``).  ``u`` and ``residual`` are views of the output matrix;
    ``result[i]`` is the :class:`InverseResult` of demand ``i`` (a copy).
    """

    __slots__ = ("_out", "_tol", "_method")

    def __init__(self, out, tol: float, method: str):
        values = np.array(out, dtype=float)
        if values.ndim != 2 or values.shape[1] != N_OUT:
            raise ValueError(f"a BatchResult wraps (n, {N_OUT}) solver outputs, "
                             f"got shape {values.shape}")
        self._out = values
        self._tol = float(tol)
        self._method = method

    @classmethod
    def _wrap(cls, out: np.ndarray, tol: float, method: str) -> BatchResult:
        """Wrap the kernel output matrix (owned by the caller's solve) without copying it."""
        result = _new(cls)
        result._out = out
        result._tol = tol
        result._method = method
        return result

    def __len__(self) -> int:
        return self._out.shape[0]

    def __getitem__(self, index: int) -> InverseResult:
        return wrap_result(self._out[index].copy(), self._tol, self._method)

    @property
    def method(self) -> str:
        return self._method

    @property
    def u(self) -> np.ndarray:
        """(n, 2) [F_in, delta] per demand: a view of the output matrix."""
        return self._out[:, :2]

    @property
    def drive_force(self) -> np.ndarray:
        return self._out[:, O_FORCE].copy()

    @property
    def steer(self) -> np.ndarray:
        return self._out[:, O_STEER].copy()

    @property
    def residual(self) -> np.ndarray:
        """(n, 3) unweighted residuals: a view of the output matrix."""
        return self._out[:, O_RES0:O_RES2 + 1]

    @property
    def residual_norm(self) -> np.ndarray:
        return self._out[:, O_NORM].copy()

    @property
    def iterations(self) -> np.ndarray:
        return self._out[:, O_ITER].astype(np.int64)

    @property
    def reason_codes(self) -> np.ndarray:
        """Index into :data:`REASONS` per demand."""
        return self._out[:, O_REASON].astype(np.int64)

    @property
    def reasons(self) -> np.ndarray:
        """The reason names per demand (an array of str)."""
        return _REASON_NAMES[self.reason_codes]

    @property
    def converged(self) -> np.ndarray:
        return self._out[:, O_REASON] == R_CONVERGED

    @property
    def residual_ok(self) -> np.ndarray:
        return self._out[:, O_NORM] <= self._tol

    @property
    def force_ok(self) -> np.ndarray:
        return self._out[:, O_FORCE_OK] > 0.5

    @property
    def steer_ok(self) -> np.ndarray:
        return self._out[:, O_STEER_OK] > 0.5

    @property
    def friction_usage(self) -> np.ndarray:
        return self._out[:, O_USAGE].copy()

    @property
    def friction_ellipse_ok(self) -> np.ndarray:
        return self._out[:, O_USAGE] <= _ELLIPSE_LIMIT

    @property
    def ellipse_violations(self) -> np.ndarray:
        return self._out[:, O_VIOLATIONS].astype(np.int64)

    @property
    def feasible(self) -> np.ndarray:
        """All four checks of :attr:`InverseResult.feasible`, per demand."""
        return self.residual_ok & self.force_ok & self.steer_ok & self.friction_ellipse_ok

    def __repr__(self) -> str:
        return (f"BatchResult(n={len(self)}, converged={int(self.converged.sum())}, "
                f"feasible={int(self.feasible.sum())}, method={self._method!r})")
