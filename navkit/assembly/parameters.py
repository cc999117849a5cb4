"""Typed reading of configuration tables (composition and scenario files).

Component parameters are the fields of the component's dataclass (or its constructor's
annotated parameters). A table is checked key by key against those types: an unknown
key gets the valid keys and a "did you mean"; a wrong type gets the key path, what was
expected and what was found. Nothing is silently replaced by a default.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import re
import textwrap
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal, Union

from navkit.errors import ConfigError, did_you_mean, is_stop, raised_text

NO_DEFAULT = object()


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One configurable parameter: its name, type and default (``NO_DEFAULT`` if required)."""

    name: str
    annotation: Any
    default: Any = NO_DEFAULT

    @property
    def required(self) -> bool:
        return self.default is NO_DEFAULT

    def describe(self) -> str:
        default = "required" if self.required else f"default {self.default!r}"
        return f"{self.name}: {describe_type(self.annotation)} ({default})"


def parameters_of(cls: type) -> dict[str, Parameter]:
    """The configurable parameters of a component class or settings dataclass."""
    hints = typing.get_type_hints(cls)
    if dataclasses.is_dataclass(cls):
        result = {}
        for f in dataclasses.fields(cls):
            if not f.init or f.name.startswith("_"):
                continue
            if f.default is not dataclasses.MISSING:
                default = f.default
            elif f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
            else:
                default = NO_DEFAULT
            result[f.name] = Parameter(f.name, hints.get(f.name, Any), default)
        return result
    result = {}
    for p in inspect.signature(cls).parameters.values():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        default = NO_DEFAULT if p.default is inspect.Parameter.empty else p.default
        result[p.name] = Parameter(p.name, hints.get(p.name, Any), default)
    return result


@dataclasses.dataclass(frozen=True)
class ParameterDoc:
    """What a parameter's attribute docstring says: ``unit`` (the leading ``[...]``, e.g.
    ``"m"``, ``"1/m"``; ``""`` for none) and ``text`` (the rest, whitespace folded)."""

    unit: str
    text: str


_UNIT = re.compile(r"^\[([^\]]*)\]\s*")


def parameter_docs(cls: type) -> dict[str, ParameterDoc]:
    """The attribute docstrings of ``cls``'s fields (and its bases'): the string literal
    written on the line after a field, as Sphinx reads it::

        margin_m: float = 0.0
        '''[m] Extra clearance required beyond contact.'''

    Fields without one are absent; so is everything when the source cannot be read (a
    class defined in ``exec``). A subclass's docstring of a field replaces its base's."""
    docs: dict[str, ParameterDoc] = {}
    for klass in reversed(cls.__mro__):
        if klass is object:
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = next((node.body for node in tree.body if isinstance(node, ast.ClassDef)), [])
        for node, following in zip(body, body[1:], strict=False):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(following, ast.Expr)
                and isinstance(following.value, ast.Constant)
                and isinstance(following.value.value, str)
            ):
                text = " ".join(inspect.cleandoc(following.value.value).split())
                match = _UNIT.match(text)
                docs[node.target.id] = ParameterDoc(
                    match.group(1) if match else "", text[match.end() :] if match else text
                )
    return docs


def check_readable(cls: type) -> None:
    """Raise ``TypeError`` if a parameter of ``cls`` has a type navkit cannot read from TOML
    (or annotations that cannot be resolved). Called when a component is registered."""
    try:
        params = parameters_of(cls)
    except Exception as exc:  # NameError from a TYPE_CHECKING-only name, and the like
        raise TypeError(f"its parameter annotations cannot be resolved: {type(exc).__name__}: {exc}") from exc
    for p in params.values():
        _check_annotation(p.annotation, p.name)


def _check_annotation(annotation: Any, name: str) -> None:
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if annotation in (Any, bool, int, float, str) or origin is Literal:
        return
    if origin in (Union, types.UnionType):
        for a in args:
            if a is not type(None):
                _check_annotation(a, name)
        return
    if origin is tuple:
        for a in args:
            if a is not Ellipsis:
                _check_annotation(a, name)
        return
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        check_readable(annotation)
        return
    raise TypeError(
        f"parameter {name!r} has type {annotation!r}, which a TOML file cannot give; use bool, int, float, str, "
        "Literal[...], tuple[X, ...], a dataclass, or a union of these"
    )


def check_keys(
    table: Mapping[str, Any], valid: Sequence[str], source: str, key_path: str = "", what: str = "key"
) -> None:
    """Raise :class:`ConfigError` at the first key of ``table`` not in ``valid``, with a
    "did you mean" and the valid ones (``what`` names them: "key", "section")."""
    for key in table:
        if key not in valid:
            path = f"{key_path}.{key}" if key_path else key
            raise ConfigError(
                source, path, f"unknown {what}{did_you_mean(key, valid)}; valid {what}s: {', '.join(valid)}"
            )


def looks_like_path(text: str) -> bool:
    """Whether a name given for a preset or a scenario is a file's path instead: it ends in
    ``.toml`` or holds a path separator."""
    return text.endswith(".toml") or "/" in text or "\\" in text


def build(cls: type, table: Mapping[str, Any], source: str, key_path: str, what: str | None = None) -> Any:
    """Instantiate ``cls`` from a configuration table, checking every key and type.

    ``what`` names the thing in messages ("cost term 'clearance'"); a constructor that
    raises ``ValueError`` or ``TypeError`` is reported at ``key_path``.
    """
    what = what or cls.__name__
    params = parameters_of(cls)
    if not isinstance(table, Mapping):
        raise ConfigError(source, key_path, f"expected a table for {what}, found {_found(table)}")
    kwargs = {}
    for key, value in table.items():
        path = _join(key_path, key)
        if key not in params:
            valid = ", ".join(sorted(params)) or "(it takes none)"
            raise ConfigError(
                source, path, f"unknown parameter of {what}{did_you_mean(key, params)}; valid parameters: {valid}"
            )
        kwargs[key] = convert(value, params[key].annotation, source, path)
    for p in params.values():
        if p.required and p.name not in kwargs:
            raise ConfigError(
                source, _join(key_path, p.name), f"missing; {what} requires {describe_type(p.annotation)}"
            )
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ConfigError(source, key_path, f"{what} rejected its parameters: {exc}") from None
    except BaseException as exc:  # a plugin's constructor may raise anything, sys.exit included; name it
        if is_stop(exc):
            raise
        raise ConfigError(source, key_path, f"{what} failed to build: {raised_text(exc)}") from (
            exc if isinstance(exc, Exception) else None
        )


def convert(value: Any, annotation: Any, source: str, path: str) -> Any:
    """Check ``value`` against ``annotation`` and convert TOML forms (lists to tuples,
    integers to floats, tables to dataclasses). Raises :class:`ConfigError` at ``path``."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if annotation is Any:
        return value
    if origin in (Union, types.UnionType):
        errors = []
        for option in args:
            if option is type(None):
                continue
            try:
                return convert(value, option, source, path)
            except ConfigError as exc:
                errors.append(exc)
        raise ConfigError(source, path, f"expected {describe_type(annotation)}, found {_found(value)}")
    if origin is Literal:
        if value in args and type(value) is type(next(a for a in args if a == value)):
            return value
        names = [str(a) for a in args]
        hint = did_you_mean(value, names) if isinstance(value, str) else ""
        raise ConfigError(source, path, f"expected {describe_type(annotation)}, found {_found(value)}{hint}")
    if annotation is bool:
        if isinstance(value, bool):
            return value
    elif annotation is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif annotation is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif annotation is str:
        if isinstance(value, str):
            return value
    elif origin is tuple:
        if isinstance(value, list):
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(convert(v, args[0], source, f"{path}[{i}]") for i, v in enumerate(value))
            if len(value) == len(args):
                return tuple(
                    convert(v, a, source, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True))
                )
    elif dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        if isinstance(value, Mapping):
            return build(annotation, value, source, path)
    else:
        raise TypeError(f"navkit cannot read parameters of type {annotation!r} (at {path})")
    raise ConfigError(source, path, f"expected {describe_type(annotation)}, found {_found(value)}")


def describe_type(annotation: Any) -> str:
    """A phrase for messages: ``a number``, ``one of 'minmax', 'none'``, ``a list of numbers``."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if annotation is Any:
        return "any value"
    if origin in (Union, types.UnionType):
        return " or ".join(describe_type(a) for a in args if a is not type(None))
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(describe_type(args[0]))}"
        return f"a list of {len(args)} values ({', '.join(describe_type(a) for a in args)})"
    if dataclasses.is_dataclass(annotation):
        keys = ", ".join(f.name for f in dataclasses.fields(annotation) if f.init)
        return f"a table with keys {keys}"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
        annotation, repr(annotation)
    )


def _plural(phrase: str) -> str:
    for article in ("a ", "an "):
        if phrase.startswith(article):
            rest = phrase[len(article) :]
            if rest.startswith("list of "):
                return "lists of " + rest[len("list of ") :]
            head, sep, tail = rest.partition(" with ")
            return head + "s" + sep + tail
    return phrase


def _found(value: Any) -> str:
    kind = {bool: "boolean", int: "integer", float: "float", str: "string", list: "array", dict: "table"}.get(
        type(value), type(value).__name__
    )
    if isinstance(value, float) and not math.isfinite(value):
        return f"{value} (float)"
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return f"{shown} ({kind})"


def _join(key_path: str, key: str) -> str:
    return f"{key_path}.{key}" if key_path else key
