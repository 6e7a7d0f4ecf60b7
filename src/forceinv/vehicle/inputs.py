"""Checks of the vectors a user hands a model's Python wrapper.

The compiled kernels (``derivatives_packed``, ``response_packed``) index their
arguments without bounds checks: a state one entry short is read out of bounds
and returns garbage.  The convenient wrappers (``derivatives`` of every model
module, ``kinematic.inverse``) therefore check shapes and finiteness here,
once per call; the controllers and plants call the kernels directly and pay
nothing.
"""

from __future__ import annotations

import math

import numpy as np

from forceinv.errors import ModelInputError
from forceinv.vehicle import parameter_vector as pv


def checked_vector(model: str, kind: str, values, names: tuple[str, ...]) -> np.ndarray:
    """``values`` as a finite float64 vector with one entry per name in ``names``.

    Parameters
    ----------
    model : str
        The model's name, for the message (e.g. ``"dynamic"``).
    kind : str
        What the vector is, for the message (``"state"`` or ``"command"``).
    values : array_like
        The vector to check.
    names : tuple of str
        The entries' names (the model's ``STATE`` or ``COMMAND``).

    Returns
    -------
    numpy.ndarray
        A C-contiguous float64 vector of ``len(names)`` finite entries (``values``
        itself when it already is one).

    Raises
    ------
    ModelInputError
        ``values`` is not numbers, has another shape or holds NaN or infinity;
        the message names the expected length and the entries.
    """
    try:
        vector = np.ascontiguousarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelInputError(f"{model} model: {kind} must be numbers ({', '.join(names)}), "
                              f"got {values!r}") from None
    if vector.shape != (len(names),):
        raise ModelInputError(f"{model} model: {kind} must have {len(names)} entries "
                              f"({', '.join(names)}), got shape {vector.shape}")
    if not np.all(np.isfinite(vector)):
        bad = [f"{name}={value!r}" for name, value in zip(names, vector.tolist(), strict=True)
               if not math.isfinite(value)]
        raise ModelInputError(f"{model} model: {kind} must be finite, got {', '.join(bad)}")
    return vector


def check_brakes(model: str, brake: float, handbrake: float) -> None:
    """Refuse a brake or handbrake fraction outside [0, 1] (or NaN).

    Parameters
    ----------
    model : str
        The model's name, for the message.
    brake : float
        The service-brake fraction.
    handbrake : float
        The handbrake fraction.

    Raises
    ------
    ModelInputError
        Naming the first channel outside [0, 1].
    """
    for name, value in (("brake", brake), ("handbrake", handbrake)):
        if not 0.0 <= value <= 1.0:
            raise ModelInputError(f"{model} model: command {name}={value!r} must lie in [0, 1] "
                                  "(a fraction of the car's maximum)")


def checked_params(p: np.ndarray, params) -> np.ndarray:
    """``p`` (what the model's ``pack`` made of ``params``), checked when ``params`` was an
    already packed vector; VehicleParams were checked when they were made.

    Parameters
    ----------
    p : numpy.ndarray
        The packed vector the kernel will read.
    params : VehicleParams or numpy.ndarray
        What the caller passed.

    Returns
    -------
    numpy.ndarray
        ``p``.

    Raises
    ------
    ParameterError
        A bad packed vector (:func:`forceinv.vehicle.parameter_vector.validate`).
    """
    return pv.validate(p) if isinstance(params, np.ndarray) else p


def model_inputs(model: str, state, command, state_names: tuple[str, ...],
                 command_names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``(state, command)`` of a model, each checked by :func:`checked_vector`.

    Parameters
    ----------
    model : str
        The model's name, for the messages.
    state : array_like
        The state, one entry per name in ``state_names``.
    command : array_like
        The command, one entry per name in ``command_names``.
    state_names : tuple of str
        The model's ``STATE``.
    command_names : tuple of str
        The model's ``COMMAND``.

    Returns
    -------
    tuple of numpy.ndarray
        The checked float64 state and command.

    Raises
    ------
    ModelInputError
        Either vector is malformed or not finite.
    """
    return (checked_vector(model, "state", state, state_names),
            checked_vector(model, "command", command, command_names))


def channel_inputs(model: str, state, command, state_names: tuple[str, ...],
                   command_names: tuple[str, ...], command4_names: tuple[str, ...],
                   p: np.ndarray, params) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """The checked inputs of a model that takes two or four command channels.

    A command with one entry per name in ``command4_names`` is the four-channel
    form (the last two entries brake and handbrake, each in [0, 1]); any other
    is checked as the two-channel ``command_names``.  The checks run in the
    order :func:`model_inputs`, :func:`checked_params`, :func:`check_brakes`.

    Parameters
    ----------
    model : str
        The model's name, for the messages.
    state : array_like
        The state, one entry per name in ``state_names``.
    command : array_like
        The command (two- or four-channel).
    state_names : tuple of str
        The model's ``STATE``.
    command_names : tuple of str
        The model's ``COMMAND``.
    command4_names : tuple of str
        The model's ``COMMAND4``.
    p : numpy.ndarray
        The packed vector the kernel will read.
    params : VehicleParams or numpy.ndarray
        What the caller passed.

    Returns
    -------
    tuple
        ``(state, command, p, four_channel)``: the checked arrays and whether
        the command is the four-channel form.

    Raises
    ------
    ModelInputError
        A malformed or non-finite vector, or a brake or handbrake outside [0, 1].
    ParameterError
        A bad packed vector.
    """
    four_channel = np.shape(command) == (len(command4_names),)
    state, command = model_inputs(model, state, command, state_names,
                                  command4_names if four_channel else command_names)
    p = checked_params(p, params)
    if four_channel:
        check_brakes(model, command[2], command[3])
    return state, command, p, four_channel
