"""Linearisation and controllability of the vehicle models (thesis sec. 2.2, eq. 3-5).

:func:`kinematic_linearization` gives the Jacobians A = df/dx, B = df/du of
eq. (3) at an operating point:

* ``model="kinematic"`` (:mod:`forceinv.vehicle.kinematic`, eq. 1-2 with
  dv/dt = a): the closed form of eq. (4);
* ``model="dynamic"`` (:mod:`forceinv.vehicle.dynamic`): B from the exact
  input partials of the planar force balance, A by central differences of the
  compiled ``derivatives_packed`` (the kernels carry no state partials).

:func:`controllability` builds the matrix of eq. (5), C = [B, AB, ...,
A^(n-1) B], and reports its rank, singular values and the state directions it
cannot reach.

Conventions.  ISO 8855 (y left, yaw and steer positive counter-clockwise)
where the thesis has +y right.  Mirroring the thesis' frame into ours flips y,
yaw and steer together, and eq. (1)-(2) are unchanged by that flip, so eq. (4)
keeps its form entry for entry; what changed sign is the meaning of each
positive value (a positive steer is a left turn here).  The order of the
inputs differs: the thesis writes u = [psi, a], the model here u = ``COMMAND``
= (accel, steer), so the two columns of B are swapped against eq. (4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import ModelInputError
from forceinv.vehicle import dynamic, inputs, kinematic, planar
from forceinv.vehicle import parameter_vector as pv

__all__ = ["FD_STEP", "LINEARIZED_MODELS", "RANK_RTOL", "ControllabilityReport",
           "controllability", "finite_difference_linearization", "kinematic_linearization"]

LINEARIZED_MODELS = {"kinematic": kinematic, "dynamic": dynamic}
"""The models :func:`kinematic_linearization` linearises, by name."""

FD_STEP = 1e-6
"""Relative central-difference step: entry i moves by FD_STEP * max(1, |z_i|)."""

RANK_RTOL = 1e-9
"""A singular value of the rescaled controllability matrix at or below RANK_RTOL times the
largest counts as lost (see :func:`controllability`)."""


def _model_module(model: str):
    try:
        return LINEARIZED_MODELS[model]
    except KeyError:
        raise ModelInputError(f"unknown model {model!r} for the linearisation; choose one of "
                              f"{', '.join(LINEARIZED_MODELS)}") from None


def _checked(model: str, state, command, params):
    module = _model_module(model)
    state, command = inputs.model_inputs(model, state, command, module.STATE, module.COMMAND)
    return module, state, command, inputs.checked_params(module.pack(params), params)


def _central_differences(module, state, command, p, step):
    """(A, B) by central differences of ``module.derivatives_packed`` (the unchecked kernel)."""

    def rates(x, u):
        return module.derivatives_packed(x, u, p)

    def column(vector, index, evaluate):
        h = step * max(1.0, abs(vector[index]))
        plus, minus = vector.copy(), vector.copy()
        plus[index] += h
        minus[index] -= h
        return (evaluate(plus) - evaluate(minus)) / (2.0 * h)

    a_matrix = np.column_stack([column(state, i, lambda x: rates(x, command))
                                for i in range(state.shape[0])])
    b_matrix = np.column_stack([column(command, j, lambda u: rates(state, u))
                                for j in range(command.shape[0])])
    return a_matrix, b_matrix


def finite_difference_linearization(params, state, command, model: str = "kinematic",
                                    step: float = FD_STEP) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of eq. (3) by central differences of a model's ``derivatives``.

    Entry i of the state or command moves by ``step * max(1, |z_i|)`` either
    way; the error is of order step^2 where the model is smooth.  The
    reference against which :func:`kinematic_linearization` is checked, and
    the A of the dynamic model.

    Parameters
    ----------
    params : VehicleParams or numpy.ndarray
        The car, or an already packed vector (checked).
    state : array_like
        The operating state, the model's ``STATE``.
    command : array_like
        The operating command, the model's ``COMMAND``.
    model : str
        ``"kinematic"`` or ``"dynamic"``.
    step : float
        The relative step, finite and in (0, 0.1).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B)``: A is n x n (d(state rate)/d state), B is n x m
        (d(state rate)/d command), rows and columns in ``STATE`` / ``COMMAND`` order.

    Raises
    ------
    ModelInputError
        An unknown model, a malformed or non-finite state or command, or a bad step.
    ParameterError
        A bad packed parameter vector.
    """
    if not (isinstance(step, (int, float)) and math.isfinite(step) and 0.0 < step < 0.1):
        raise ModelInputError(f"invalid step={step!r}: must be a finite number in (0, 0.1)")
    module, state, command, p = _checked(model, state, command, params)
    return _central_differences(module, state, command, p, float(step))


def _kinematic_jacobians(state, command, wheelbase):
    """Eq. (4) in ``kinematic.STATE`` / ``COMMAND`` order (B's columns: accel, steer)."""
    yaw, v = state[kinematic.YAW], state[kinematic.V]
    steer = command[1]
    a_matrix = np.zeros((4, 4))
    a_matrix[kinematic.X, kinematic.YAW] = -v * math.sin(yaw)
    a_matrix[kinematic.X, kinematic.V] = math.cos(yaw)
    a_matrix[kinematic.Y, kinematic.YAW] = v * math.cos(yaw)
    a_matrix[kinematic.Y, kinematic.V] = math.sin(yaw)
    a_matrix[kinematic.YAW, kinematic.V] = math.tan(steer) / wheelbase
    b_matrix = np.zeros((4, 2))
    b_matrix[kinematic.V, 0] = 1.0
    b_matrix[kinematic.YAW, 1] = v / (wheelbase * math.cos(steer) ** 2)
    return a_matrix, b_matrix


def _dynamic_jacobians(state, command, p):
    """B exact from the planar response's input partials; A by central differences."""
    switch = p[pv.P_SWITCH_SPEED]
    v_x = state[dynamic.V_X]
    if abs(v_x - switch) <= FD_STEP * max(1.0, abs(v_x)):
        raise ModelInputError(f"dynamic model: v_x={v_x!r} sits on the kinematic switch speed "
                              f"{switch!r} m/s, where the model changes branch and has no "
                              "derivative; linearise a little above or below it")
    a_matrix, _ = _central_differences(dynamic, state, command, p, FD_STEP)
    response = dynamic.response_packed(state, command[0], command[1], p)
    b_matrix = np.zeros((6, 2))
    for row, (d_force, d_steer) in ((dynamic.V_X, (planar.R_DVX_DF, planar.R_DVX_DSTEER)),
                                    (dynamic.V_Y, (planar.R_DVY_DF, planar.R_DVY_DSTEER)),
                                    (dynamic.YAW_RATE, (planar.R_DR_DF, planar.R_DR_DSTEER))):
        b_matrix[row] = response[d_force], response[d_steer]
    return a_matrix, b_matrix


def kinematic_linearization(params, state, command,
                            model: str = "kinematic") -> tuple[np.ndarray, np.ndarray]:
    """Jacobians A = df/dx, B = df/du at an operating point (eq. 3-4).

    For the kinematic bicycle (state (x, y, yaw, v) at the rear axle, command
    (accel, steer)) this is eq. (4)::

        A = [[0, 0, -v sin(yaw), cos(yaw)],      B = [[0, 0],
             [0, 0,  v cos(yaw), sin(yaw)],           [0, 0],
             [0, 0,  0,          tan(steer)/L],       [0, v sec^2(steer)/L],
             [0, 0,  0,          0]]                  [1, 0]]

    the same entries as the thesis' eq. (4) with B's columns in our command
    order (accel, steer) instead of the thesis' (psi, a).  For the dynamic
    model B is exact (the planar force balance's input partials) and A is the
    central difference of its compiled rates (no closed form is kept).

    Parameters
    ----------
    params : VehicleParams or numpy.ndarray
        The car, or an already packed vector (checked).
    state : array_like
        The operating state, the model's ``STATE``.
    command : array_like
        The operating command, the model's ``COMMAND``.
    model : str
        ``"kinematic"`` (:mod:`forceinv.vehicle.kinematic`) or ``"dynamic"``
        (:mod:`forceinv.vehicle.dynamic`).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B)``, rows and columns in the model's ``STATE`` / ``COMMAND`` order.

    Raises
    ------
    ModelInputError
        An unknown model, a malformed or non-finite state or command, or (dynamic
        model) a v_x on the kinematic switch speed, where the model has no derivative.
    ParameterError
        A bad packed parameter vector.
    """
    module, state, command, p = _checked(model, state, command, params)
    if module is kinematic:
        return _kinematic_jacobians(state, command, float(p[pv.P_WHEELBASE]))
    return _dynamic_jacobians(state, command, p)


@dataclass(frozen=True)
class ControllabilityReport:
    """The Kalman controllability test of eq. (5) for one pair (A, B).

    Attributes
    ----------
    matrix : numpy.ndarray
        C = [B, AB, ..., A^(n-1) B] of eq. (5), n x (n m), in the model's units.
    singular_values : numpy.ndarray
        The n singular values of ``matrix``, largest first.
    scaled_singular_values : numpy.ndarray
        The n singular values of the rescaled matrix (see :func:`controllability`)
        divided by the largest: the numbers the rank is counted on.
    rank : int
        The number of ``scaled_singular_values`` above ``rtol``.
    rtol : float
        The relative rank tolerance used.
    lost_directions : numpy.ndarray
        (n - rank) x n: an orthonormal basis of the state directions C does
        not reach (its left singular vectors beyond the rank), each signed
        so that its largest entry is positive.
    state_names : tuple of str
        The states' names, for :meth:`lost_share` and printing.
    """

    matrix: np.ndarray
    singular_values: np.ndarray
    scaled_singular_values: np.ndarray
    rank: int
    rtol: float
    lost_directions: np.ndarray
    state_names: tuple[str, ...]

    @property
    def full_rank(self) -> bool:
        """Whether the linearised model is controllable (rank n)."""
        return self.rank == self.matrix.shape[0]

    def lost_share(self) -> dict[str, float]:
        """How much of each state's unit vector lies in the unreached subspace (0 to 1).

        1 means the linearised inputs cannot move that state at all, 0 that
        it is fully reachable; the basis in ``lost_directions`` is not unique,
        these shares are.
        """
        shares = np.linalg.norm(self.lost_directions, axis=0)
        return {name: float(share) for name, share in zip(self.state_names, shares, strict=True)}


def _kalman_matrix(a_matrix, b_matrix):
    blocks = [b_matrix]
    for _ in range(a_matrix.shape[0] - 1):
        blocks.append(a_matrix @ blocks[-1])
    return np.hstack(blocks)


def _padded_singular_values(matrix, n):
    values = np.linalg.svd(matrix, compute_uv=False)
    return np.concatenate([values, np.zeros(n - values.shape[0])])


def controllability(A, B, state_names=None, rtol: float = RANK_RTOL) -> ControllabilityReport:
    """The controllability matrix of eq. (5), its rank and the directions it loses.

    The rank is counted on the Kalman matrix of the rescaled pair
    (A / rho, B D), rho the spectral norm of A and D scaling each column of B
    to unit length: a change of time unit and of input units, which leaves
    the rank and the reached subspace unchanged but keeps the blocks A^k B of
    a model with fast modes and mixed units (newtons beside radians)
    comparable.  A singular value of that matrix counts when it exceeds
    ``rtol`` times the largest.  The thesis' point about v -> 0: for the
    kinematic bicycle the steer column of B is v sec^2(steer)/L, so at v = 0
    heading and lateral position are lost and the rank drops from 4 to 2.

    Parameters
    ----------
    A : array_like
        n x n state matrix.
    B : array_like
        n x m input matrix (a length-n vector is one input).
    state_names : sequence of str, optional
        The states' names (default ``x0, x1, ...``).
    rtol : float
        The relative rank tolerance, finite and in [0, 1).

    Returns
    -------
    ControllabilityReport
        The matrix, its singular values, the rank and the lost directions.

    Raises
    ------
    ModelInputError
        Matrices of mismatched or wrong shape, non-finite entries, a wrong
        number of names or a bad ``rtol``.
    """
    try:
        a_matrix = np.array(A, dtype=np.float64)
        b_matrix = np.array(B, dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelInputError("controllability: A and B must be numeric matrices") from None
    if a_matrix.ndim != 2 or a_matrix.shape[0] != a_matrix.shape[1] or a_matrix.shape[0] == 0:
        raise ModelInputError(f"controllability: A must be square n x n, got {a_matrix.shape}")
    n = a_matrix.shape[0]
    if b_matrix.shape == (n,):
        b_matrix = b_matrix.reshape(n, 1)
    if b_matrix.ndim != 2 or b_matrix.shape[0] != n or b_matrix.shape[1] == 0:
        raise ModelInputError(f"controllability: B must be {n} x m to match A, "
                              f"got {b_matrix.shape}")
    if not (np.all(np.isfinite(a_matrix)) and np.all(np.isfinite(b_matrix))):
        raise ModelInputError("controllability: A and B must be finite")
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and 0.0 <= rtol < 1.0):
        raise ModelInputError(f"invalid rtol={rtol!r}: must be a finite number in [0, 1)")
    names = tuple(f"x{i}" for i in range(n)) if state_names is None else tuple(state_names)
    if len(names) != n:
        raise ModelInputError(f"controllability: {len(names)} state names for {n} states")
    matrix = _kalman_matrix(a_matrix, b_matrix)
    rho = float(np.linalg.norm(a_matrix, 2))
    column_norms = np.linalg.norm(b_matrix, axis=0)
    scaled = _kalman_matrix(a_matrix / rho if rho > 0.0 else a_matrix,
                            b_matrix / np.where(column_norms > 0.0, column_norms, 1.0))
    left, scaled_values, _ = np.linalg.svd(scaled)
    scaled_values = np.concatenate([scaled_values, np.zeros(n - scaled_values.shape[0])])
    if scaled_values[0] > 0.0:
        scaled_values = scaled_values / scaled_values[0]
    rank = int(np.count_nonzero(scaled_values > rtol))
    lost = left[:, rank:].T.copy()
    for direction in lost:  # each with its largest entry positive, for readable printing
        direction *= math.copysign(1.0, direction[np.argmax(np.abs(direction))])
    return ControllabilityReport(matrix=matrix,
                                 singular_values=_padded_singular_values(matrix, n),
                                 scaled_singular_values=scaled_values, rank=rank,
                                 rtol=float(rtol), lost_directions=lost, state_names=names)
