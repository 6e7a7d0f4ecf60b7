"""Controller settings as small frozen dataclasses, and the one conversion of flat options.

A controller's options are grouped into :class:`Settings` subclasses (one
per concern: the inverse solve, the speed loop, the feedback law), each field
declared with :func:`number`, :func:`choice` or :func:`flag` and documented by
a one-line docstring.  :meth:`Settings.__post_init__` is the one validator: it
checks every field once, with one message naming the field (numbers through
:func:`forceinv.control.base.check_number`), then the cross-field rules of
:meth:`Settings.check`.

Constructors take the settings objects.  Flat keyword options (the CLI, a
sweep's ``options``, ``control.make(name, kp_heading=0.9)``) are converted in
one place, :func:`settings_from_options`: each flat option names a field of
exactly one of the controller's settings groups, and an option that names none
is an :class:`~forceinv.errors.OptionError` naming it.  A field's flat option is
its name unless the field declares another (``option="q_cte"`` for
``Weights.cte``); messages and :meth:`Settings.option_names` use the flat name.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from forceinv.control.base import check_number
from forceinv.errors import OptionError

__all__ = ["Settings", "SettingsTypeError", "choice", "flag", "number", "option_name",
           "settings_from_options"]


class SettingsTypeError(OptionError, TypeError):
    """A settings keyword given an object of another type (an OptionError and a TypeError)."""


def number(default, *, minimum: float = 0.0, strict: bool = False, integer: bool = False,
           optional: bool = False, below: float | None = None, option: str | None = None):
    """A numeric settings field: finite and >= (> with ``strict``) ``minimum``
    (``minimum=-math.inf``: any finite number) and, with ``below``, < ``below``;
    ``None`` allowed with ``optional``.  ``option`` is the flat option name when it
    is not the field's name (messages name the flat option)."""

    def check(name, value):
        if value is None and optional:
            return None
        try:
            number_value = check_number(name, value, minimum, strict=strict, integer=integer)
        except ValueError as exc:
            raise OptionError(str(exc)) from None
        if below is not None and not number_value < below:
            raise OptionError(f"invalid {name}={value!r}: must lie in [{minimum}, {below})")
        return number_value

    metadata = {"check": check}
    if option is not None:
        metadata["option"] = option
    return field(default=default, metadata=metadata)


def choice(default: str, choices: tuple[str, ...]):
    """A settings field taking one of ``choices``."""

    def check(name, value):
        if not isinstance(value, str) or value not in choices:
            raise OptionError(f"invalid {name}={value!r}: choose one of {', '.join(choices)}")
        return value

    return field(default=default, metadata={"check": check})


def flag(default: bool):
    """A boolean settings field (True/False, or the integers 0/1)."""

    def check(name, value):
        if isinstance(value, (bool, np.bool_)) or (isinstance(value, int) and value in (0, 1)):
            return bool(value)
        raise OptionError(f"invalid {name}={value!r}: must be True or False")

    return field(default=default, metadata={"check": check})


def option_name(item: dataclasses.Field) -> str:
    """The flat keyword option of a settings field (``q_cte`` for ``Weights.cte``)."""
    return item.metadata.get("option") or item.name


@dataclass(frozen=True)
class Settings:
    """Base of the controller settings: validates every field on construction.

    Subclasses are frozen dataclasses whose fields come from :func:`number`,
    :func:`choice` or :func:`flag`; :meth:`check` adds rules between fields.
    """

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):
            check = item.metadata.get("check")
            if check is not None:
                value = check(option_name(item), getattr(self, item.name))
                object.__setattr__(self, item.name, value)
        self.check()

    def check(self) -> None:
        """Rules between fields (hook); raise :class:`OptionError` naming the field."""

    def replace(self, **changes) -> Settings:
        """A validated copy with some fields (by field name) changed."""
        return dataclasses.replace(self, **changes)

    def with_options(self, **options) -> Settings:
        """A validated copy with some fields, named by their flat options, changed."""
        fields = self.option_fields()
        return dataclasses.replace(self, **{fields[name]: value for name, value in options.items()})

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        """The flat options this group takes (a field's name unless it declares another)."""
        return tuple(option_name(item) for item in dataclasses.fields(cls))

    @classmethod
    def option_fields(cls) -> dict[str, str]:
        """Flat option -> field name, for every field."""
        return {option_name(item): item.name for item in dataclasses.fields(cls)}


def settings_from_options(defaults: Mapping[str, Settings], options: Mapping, owner: str,
                          other_options: tuple[str, ...] = ()) -> dict[str, Settings]:
    """Settings groups from settings objects and flat options: the one conversion.

    Parameters
    ----------
    defaults : mapping of str to Settings
        The controller's settings groups: constructor keyword -> default object.
    options : mapping
        Constructor keywords: a group's keyword with a settings object of its
        type (or ``None``: the default), and flat options, each the flat option
        of a field of one group (:meth:`Settings.option_names`).  A flat option
        overrides that field of its group's object.
    owner : str
        The controller's name, for messages.
    other_options : tuple of str
        The constructor's other keywords (listed in the message for an unknown option).

    Returns
    -------
    dict of str to Settings
        One validated settings object per group.

    Raises
    ------
    SettingsTypeError
        A group keyword with an object of another type (an OptionError and a TypeError).
    OptionError
        An option no group has, or an invalid value (from the settings' validator).
    """
    remaining = dict(options)
    chosen: dict[str, Settings] = {}
    for key, default in defaults.items():
        value = remaining.pop(key, None)
        if value is None:
            value = default
        elif not isinstance(value, type(default)):
            raise SettingsTypeError(f"invalid {key}={value!r}: must be a "
                                    f"{type(default).__name__}")
        chosen[key] = value
    owners = {name: key for key, default in defaults.items() for name in default.option_names()}
    unknown = [name for name in remaining if name not in owners]
    if unknown:
        known = sorted(list(owners) + list(defaults) + list(other_options))
        raise OptionError(f"unknown option {unknown[0]!r} for controller {owner!r}; "
                          f"options: {', '.join(known)}")
    changes: dict[str, dict] = {}
    for name, value in remaining.items():
        changes.setdefault(owners[name], {})[name] = value
    return {key: chosen[key].with_options(**changes[key]) if key in changes else chosen[key]
            for key in defaults}


def positive_or_inf(name: str, value) -> float:
    """``value`` as a float when it is > 0 (``inf`` allowed: "off"), else one OptionError."""
    try:
        number_value = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"invalid {name}={value!r}: must be a number") from None
    if math.isnan(number_value) or not number_value > 0:
        raise OptionError(f"invalid {name}={value!r}: must be > 0 (inf: off)")
    return number_value
