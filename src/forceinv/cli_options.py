"""Controller options on the command line: ``--set KEY=VALUE``, typed by the controller.

A controller takes flat keyword options (``control.make("stanley", k=1.5)``):
the fields of its settings groups (:class:`~forceinv.control.settings.Settings`
subclasses, converted by
:func:`~forceinv.control.settings.settings_from_options`) or, for the
geometric controllers, its constructor's keywords.  :func:`option_specs` lists
them with their types and defaults, read from the settings dataclasses and the
constructor signatures; :func:`parse_set_options` turns ``["k=1.5", ...]``
into typed keyword options for one controller, and :func:`options_for` does it
for several controllers at once (each gets the keys it accepts).

Values are typed by the option: ``float`` (``inf`` and ``-inf`` allowed),
``int``, ``bool`` (``true``/``false``, ``1``/``0``, ``yes``/``no``,
``on``/``off``), a string or one of a field's choices; an option that may be
unset also takes ``none``.  The settings' own validator still checks ranges.
The keywords that choose the internal model (``internal_model``,
``internal_params``, ``internal_config``) and the settings-group keywords
(which take objects) are not ``--set`` options: the internal model is chosen
with ``--internal-model`` and ``--mu-assumed``.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import re
import textwrap
from dataclasses import dataclass

from forceinv.errors import OptionError

__all__ = ["OptionSpec", "describe_options", "option_specs", "options_for", "parse_assignments",
           "parse_set_options", "plain_text"]

INTERNAL_MODEL_KEYWORDS = ("internal_model", "internal_params", "internal_config")
"""Constructor keywords that choose the internal model: not ``--set`` options."""
KINDS = ("float", "int", "bool", "str")
TRUE_WORDS = ("true", "1", "yes", "on")
FALSE_WORDS = ("false", "0", "no", "off")
NONE_WORDS = ("none", "null")


@dataclass(frozen=True)
class OptionSpec:
    """One ``--set`` option of a controller: its key, type, default and description."""

    name: str
    """The flat keyword (``q_cte``, ``max_iter``)."""
    kind: str
    """The value type: one of ``float``, ``int``, ``bool``, ``str``."""
    default: object
    """The controller's default value."""
    optional: bool = False
    """Whether ``none`` (unset: the controller decides) is accepted."""
    choices: tuple[str, ...] | None = None
    """The accepted strings of a choice option (None: any string, or not a string option)."""
    doc: str = ""
    """One-paragraph description (from the settings field's docstring; may be empty)."""

    def type_text(self) -> str:
        """The expected type in words (``float``, ``int or none``, ``choice``)."""
        text = "choice" if self.choices else self.kind
        return f"{text} or none" if self.optional else text

    def parse(self, text: str, controller: str = ""):
        """``text`` as a value of this option.

        Parameters
        ----------
        text : str
            The value as typed on the command line.
        controller : str, default ""
            The controller's name, for the message.

        Returns
        -------
        object
            A float, int, bool, str or None.

        Raises
        ------
        OptionError
            When ``text`` is not a value of the option's type, naming the key
            and the expected type.
        """
        word = text.strip()
        if self.optional and word.lower() in NONE_WORDS:
            return None
        if self.kind == "bool":
            if word.lower() in TRUE_WORDS:
                return True
            if word.lower() in FALSE_WORDS:
                return False
            raise self._bad(text, controller, "a bool (true/false, 1/0, yes/no)")
        if self.kind in ("float", "int"):
            try:
                number = float(word)
            except ValueError:
                raise self._bad(text, controller, f"a{'n' if self.kind == 'int' else ''} "
                                f"{self.kind}") from None
            if self.kind == "float":
                return number
            if not (math.isfinite(number) and number.is_integer()):
                raise self._bad(text, controller, "an int")
            return int(number)
        if self.choices and word not in self.choices:
            raise self._bad(text, controller, f"one of {', '.join(self.choices)}")
        return word

    def _bad(self, text: str, controller: str, expected: str) -> OptionError:
        owner = f" of controller {controller!r}" if controller else ""
        none = " or none" if self.optional else ""
        return OptionError(f"--set {self.name}={text}: option {self.name!r}{owner} takes "
                           f"{expected}{none}")


_REST_ROLE = re.compile(r":[\w:.]+:`~?([^`]*)`")
_REST_LITERAL = re.compile(r"``([^`]*)``")
_REST_INTERPRETED = re.compile(r"`([^`]*)`")


def plain_text(text: str) -> str:
    """``text`` without reST markup: ``:func:`~a.b.c``` -> ``c``, double and single backticks
    removed, ``**bold**`` -> ``bold``; whitespace runs inside lines are kept."""

    def role(match: re.Match) -> str:
        target = match.group(1)
        if match.group(0).startswith(":") and "`~" in match.group(0):
            target = target.rsplit(".", 1)[-1]
        return target

    text = _REST_ROLE.sub(role, text)
    text = _REST_LITERAL.sub(r"\1", text)
    text = _REST_INTERPRETED.sub(r"\1", text)
    return text.replace("**", "")


def _kind_of(annotation, default) -> tuple[str, bool]:
    """(kind, optional) from a type annotation (a string under postponed annotations)."""
    if annotation is inspect.Parameter.empty or annotation is None:
        for kind, python_type in (("bool", bool), ("int", int), ("float", float), ("str", str)):
            if isinstance(default, python_type):
                return kind, False
        return "str", default is None
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__",
                                                                   str(annotation))
    parts = [part.strip() for part in text.replace("Optional[", "").rstrip("]").split("|")]
    optional = "None" in parts or default is None
    for kind in KINDS:
        if kind in parts:
            return kind, optional
    return "str", optional


def _field_docs(cls) -> dict[str, str]:
    """Field name -> the docstring under its declaration, for a dataclass and its bases."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass) or klass.__module__ == "builtins":
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, following in zip(body, body[1:], strict=False):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(following, ast.Expr)
                    and isinstance(following.value, ast.Constant)
                    and isinstance(following.value.value, str)):
                docs[node.target.id] = " ".join(plain_text(following.value.value).split())
    return docs


def _settings_specs(defaults) -> dict[str, OptionSpec]:
    from forceinv.control.settings import option_name

    specs: dict[str, OptionSpec] = {}
    for group in defaults.values():
        docs = _field_docs(type(group))
        for item in dataclasses.fields(group):
            default = getattr(group, item.name)
            kind, optional = _kind_of(item.type, default)
            check = item.metadata.get("check")
            choices = None
            if check is not None:
                free = inspect.getclosurevars(check).nonlocals
                choices = tuple(free["choices"]) if "choices" in free else None
                optional = optional or bool(free.get("optional", False))
            name = option_name(item)
            doc = re.sub(rf"\s*\(option {re.escape(name)}\)", "", docs.get(item.name, ""))
            specs[name] = OptionSpec(name, kind, default, optional, choices, doc)
    return specs


def _signature_specs(cls, excluded: set[str]) -> dict[str, OptionSpec]:
    specs: dict[str, OptionSpec] = {}
    for klass in cls.__mro__:
        if "__init__" not in vars(klass) or klass is object:
            continue
        parameters = list(inspect.signature(klass.__init__).parameters.values())[1:]
        for parameter in parameters:
            if (parameter.kind not in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY)
                    or parameter.name in excluded or parameter.name in specs):
                continue
            default = None if parameter.default is parameter.empty else parameter.default
            kind, optional = _kind_of(parameter.annotation, default)
            specs[parameter.name] = OptionSpec(parameter.name, kind, default, optional)
        if not any(p.kind is p.VAR_KEYWORD for p in parameters):
            break
    return specs


def option_specs(controller: str) -> dict[str, OptionSpec]:
    """The ``--set`` options of a controller, in declaration order.

    Parameters
    ----------
    controller : str
        A controller name (see :func:`forceinv.control.names`).

    Returns
    -------
    dict of str to OptionSpec
        Key -> its type, default and description: every field of the
        controller's settings groups (by its flat option name) and every
        scalar constructor keyword, without the internal-model keywords and
        the settings-group keywords.

    Raises
    ------
    OptionError
        An unknown controller name.
    """
    from forceinv import control

    cls = control.controller_class(controller)
    groups = getattr(cls, "settings_groups", None) or {}
    specs = _settings_specs(groups)
    excluded = set(groups) | set(INTERNAL_MODEL_KEYWORDS) | set(specs)
    specs.update(_signature_specs(cls, excluded))
    return specs


def parse_assignments(items) -> list[tuple[str, str]]:
    """``["k=1.5", "solver=ipopt"]`` -> ``[("k", "1.5"), ("solver", "ipopt")]``.

    Parameters
    ----------
    items : iterable of str or None
        The ``--set`` arguments (None: none given).

    Returns
    -------
    list of (str, str)
        Key and value text per item, in order.

    Raises
    ------
    OptionError
        An item without ``=`` or with an empty key.
    """
    pairs = []
    for item in items or ():
        key, sep, value = str(item).partition("=")
        if not sep or not key.strip():
            raise OptionError(f"--set {item!r}: expected KEY=VALUE (see forceinv controllers "
                              "NAME for the keys)")
        pairs.append((key.strip(), value.strip()))
    return pairs


def _unknown(key: str, owners: str, valid) -> OptionError:
    hint = ""
    if key in INTERNAL_MODEL_KEYWORDS:
        hint = " (the internal model is chosen with --internal-model and --mu-assumed)"
    return OptionError(f"--set {key}: unknown option for {owners}{hint}; valid keys: "
                       f"{', '.join(sorted(valid)) or 'none'}")


def parse_set_options(controller: str, items) -> dict:
    """Typed keyword options for ``controller`` from ``--set KEY=VALUE`` items.

    A key given twice takes its last value.  The options are checked by
    building the controller once (its settings' validator checks ranges and
    the rules between fields).

    Parameters
    ----------
    controller : str
        A controller name.
    items : iterable of str or None
        The ``KEY=VALUE`` texts.

    Returns
    -------
    dict
        Key -> typed value, for ``control.make(controller, **options)``.

    Raises
    ------
    OptionError
        An unknown controller; a malformed item; an unknown key (one message
        listing the valid keys); a value of the wrong type (naming the key and
        the expected type); a value the controller's validator rejects.
    """
    from forceinv import control

    specs = option_specs(controller)
    options = {}
    for key, text in parse_assignments(items):
        if key not in specs:
            raise _unknown(key, f"controller {controller!r}", specs)
        options[key] = specs[key].parse(text, controller)
    if options:
        control.make(controller, **options)
    return options


def options_for(controllers, items) -> dict[str, dict]:
    """Typed keyword options per controller from ``--set`` items shared by several controllers.

    Each controller gets the keys it accepts, typed by its own settings; a key
    that no controller accepts is an error.

    Parameters
    ----------
    controllers : iterable of str
        Controller names.
    items : iterable of str or None
        The ``KEY=VALUE`` texts.

    Returns
    -------
    dict of str to dict
        Controller name -> its keyword options (empty when it accepts none of the keys).

    Raises
    ------
    OptionError
        A malformed item, a key none of the controllers accepts (listing the
        keys they do accept), or a value of the wrong type or range.
    """
    from forceinv import control

    controllers = list(dict.fromkeys(controllers))
    pairs = parse_assignments(items)
    specs = {name: option_specs(name) for name in controllers}
    for key, _ in pairs:
        if not any(key in spec for spec in specs.values()):
            valid = {k for spec in specs.values() for k in spec}
            raise _unknown(key, "any of the selected controllers "
                           f"({', '.join(controllers)})", valid)
    chosen: dict[str, dict] = {}
    for name in controllers:
        options = {key: specs[name][key].parse(text, name)
                   for key, text in pairs if key in specs[name]}
        if options:
            control.make(name, **options)
        chosen[name] = options
    return chosen


def describe_options(controller: str) -> list[str]:
    """Lines listing a controller's ``--set`` options: key, type, default and description.

    Parameters
    ----------
    controller : str
        A controller name.

    Returns
    -------
    list of str
        A header line, then one line per option.

    Raises
    ------
    OptionError
        An unknown controller name.
    """
    specs = option_specs(controller)
    lines = [f"options of {controller} (forceinv run --controller {controller} "
             "--set KEY=VALUE ...):"]
    if not specs:
        return [*lines, "  (none)"]
    width = max(len(name) for name in specs)
    types = max(len(spec.type_text()) for spec in specs.values())
    for spec in specs.values():
        default = "none" if spec.default is None else str(spec.default)
        if isinstance(spec.default, bool):
            default = "true" if spec.default else "false"
        doc = spec.doc
        if spec.choices:
            doc = f"{doc} Choices: {', '.join(spec.choices)}.".strip()
        lines.append(f"  {spec.name:<{width}}  {spec.type_text():<{types}}  "
                     f"default {default:<12} {doc}".rstrip())
    return lines
