"""The one strict base of every configuration schema (``wbc/config/``).

Every YAML a user writes (stack, robot, scenario, perception, learning, sweep)
is validated by a pydantic model derived from :class:`Strict`:

- unknown keys are errors (``extra="forbid"``): a typo never passes silently;
- numbers must be finite (``allow_inf_nan=False``): NaN and inf are refused
  with "Input should be a finite number", wherever they stand;
- a boolean is not a number: ``dt: true`` is refused instead of read as 1.0
  (pydantic's lax mode would coerce it), also inside lists, tuples and
  mappings of numbers at any depth (``waypoints: [[0, true, 0]]``), while a
  field or item that admits a boolean keeps it (``settings: {verbose: true}``).

A check that spans fields (``a < b``, a section that must cover another) is
a validator of the schema that raises :class:`FieldError` naming the field to
blame and its value, so that the error names that field rather than the
section holding both.

Errors are turned into :class:`wbc.errors.ConfigError` (file, field, value)
by :func:`wbc.config.loader.load_model`, the one way configuration errors are
reported.
"""

from __future__ import annotations

import types
import typing
from typing import Any

from pydantic import BaseModel, ConfigDict, model_validator


def _admits_bool(annotation: Any) -> bool:
    """True when ``annotation`` accepts a bool in its own right (``bool``,
    ``Any``, ``object`` or a Literal of booleans, anywhere in a union)."""
    if annotation in (bool, Any, object):
        return True
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _admits_bool(typing.get_args(annotation)[0])
    if origin is typing.Literal:
        return any(isinstance(a, bool) for a in typing.get_args(annotation))
    if origin in (typing.Union, types.UnionType):
        return any(_admits_bool(a) for a in typing.get_args(annotation))
    return False


def _is_numeric(annotation: Any) -> bool:
    """True when ``annotation`` is a number, a Literal of numbers (``True == 1``
    would match ``Literal[1]``), or a container of numbers."""
    if annotation in (int, float):
        return True
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        return any(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)
    if origin is typing.Annotated:
        return _is_numeric(args[0])
    if origin in (typing.Union, types.UnionType, list, tuple, dict, set, frozenset):
        vals = args[1:] if origin is dict else args
        return any(_is_numeric(a) for a in vals if a is not Ellipsis)
    return False


class FieldError(ValueError):
    """A validator's error about one field below the model it validates:
    ``loc`` the path from that model (names and list indices, e.g.
    ``("carry", "start_time")`` or ``(2,)``), ``value`` the offending value.
    The loader appends ``loc`` to the model's own place in the file."""

    def __init__(self, message: str, loc: tuple[str | int, ...], value: Any) -> None:
        super().__init__(message)
        self.loc = tuple(loc)
        self.value = value


class BooleanInput:
    """A boolean found where a number belongs, kept for the error message: no
    number type accepts it, so pydantic reports the field (and the list index
    or key) where it stands, and the loader shows the original ``value``."""

    __slots__ = ("value",)

    def __init__(self, value: bool) -> None:
        self.value = value

    def __repr__(self) -> str:
        return repr(self.value)


def _members(annotation: Any) -> tuple[Any, ...]:
    """The types a value of ``annotation`` may be: a union's members, else itself
    (``Annotated`` unwrapped)."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _members(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        return tuple(m for a in typing.get_args(annotation) for m in _members(a))
    return (annotation,)


def _mark_bools(annotation: Any, value: Any) -> Any:
    """``value`` with each boolean that stands where ``annotation`` wants a number
    (and no boolean), at any depth of its lists, tuples and mappings, wrapped in
    :class:`BooleanInput`; ``value`` itself when there is none.  Nested models
    are left to their own validator."""
    if isinstance(value, bool):
        numeric = _is_numeric(annotation) and not _admits_bool(annotation)
        return BooleanInput(value) if numeric else value
    if isinstance(value, (list, tuple)):
        for m in _members(annotation):
            origin, args = typing.get_origin(m), typing.get_args(m)
            if origin in (list, set, frozenset) and args:
                items = [args[0]] * len(value)
            elif origin is tuple and len(args) == 2 and args[1] is Ellipsis:
                items = [args[0]] * len(value)
            elif origin is tuple and len(args) == len(value):
                items = list(args)
            else:
                continue
            out = [_mark_bools(a, v) for a, v in zip(items, value, strict=True)]
            return out if any(o is not v for o, v in zip(out, value, strict=True)) else value
        return value
    if isinstance(value, dict):
        for m in _members(annotation):
            if typing.get_origin(m) is dict and len(typing.get_args(m)) == 2:
                vt = typing.get_args(m)[1]
                out = {k: _mark_bools(vt, v) for k, v in value.items()}
                return out if any(out[k] is not value[k] for k in value) else value
        return value
    return value


class Strict(BaseModel):
    """Base of every configuration model: see the module docstring."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_for_numbers(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        out = None
        for name, value in data.items():
            f = cls.model_fields.get(name)
            if f is None or not isinstance(value, (bool, list, tuple, dict)):
                continue
            if _is_numeric(f.annotation):
                marked = _mark_bools(f.annotation, value)
                if marked is not value:
                    out = dict(data) if out is None else out
                    out[name] = marked
        return data if out is None else out
