"""Load YAML files into pydantic models with errors that name file, field and value."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from wbc.config.base import BooleanInput, FieldError
from wbc.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


#: bounds on what a configuration file may hold; beyond them it is refused (a
#: YAML alias bomb, "billion laughs", expands a 1 kB file to 10^9 values):
#: bytes on disk, values (scalars and collections, aliases expanded) and nesting
MAX_BYTES = 8 * 2 ** 20
MAX_VALUES = 1_000_000
MAX_DEPTH = 64


class _TooLarge(Exception):
    """A YAML document beyond :data:`MAX_VALUES` or :data:`MAX_DEPTH`."""


def _measure(node: yaml.Node, depth: int, memo: dict[int, tuple[int, int] | None]
             ) -> tuple[int, int]:
    """``(values, height)`` of the YAML ``node`` with its aliases expanded, each
    shared node measured once; :class:`_TooLarge` beyond the bounds (an alias
    to a node that holds it is infinitely deep)."""
    if depth > MAX_DEPTH:
        raise _TooLarge(f"nested more than {MAX_DEPTH} levels deep")
    key = id(node)
    if key in memo:
        got = memo[key]
        if got is None:
            raise _TooLarge("an alias refers to a node that contains it")
        if depth + got[1] > MAX_DEPTH:
            raise _TooLarge(f"nested more than {MAX_DEPTH} levels deep")
        return got
    memo[key] = None
    size, height = 1, 0
    if isinstance(node, yaml.MappingNode):
        children = [c for pair in node.value for c in pair]
    elif isinstance(node, yaml.SequenceNode):
        children = node.value
    else:
        children = []
    for child in children:
        n, h = _measure(child, depth + 1, memo)
        size, height = size + n, max(height, h + 1)
        if size > MAX_VALUES:
            raise _TooLarge(f"more than {MAX_VALUES} values once its aliases are expanded")
    memo[key] = (size, height)
    return size, height


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing to compose nodes beyond :data:`MAX_DEPTH`
    (its composer recurses once per level)."""

    _depth = 0

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node | None:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _TooLarge(f"nested more than {MAX_DEPTH} levels deep")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _parse(text: str) -> Any:
    """``yaml.safe_load(text)``, refusing documents beyond the bounds before
    they are built (:class:`_TooLarge`)."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _measure(node, 0, {})
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``; a missing, unreadable, oversized or
    malformed file is a ConfigError."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("file not found", file=path)
    size = path.stat().st_size
    if size > MAX_BYTES:
        raise ConfigError(f"too large for a configuration file ({size} bytes, at most "
                          f"{MAX_BYTES})", file=path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not a text file (not UTF-8 at byte {exc.start})", file=path) from None
    except OSError as exc:
        raise ConfigError(f"cannot be read: {exc.strerror or exc}", file=path) from None
    try:
        data = _parse(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", exc)
        raise ConfigError(f"not valid YAML{where}: {problem}", file=path) from None
    except _TooLarge as exc:
        raise ConfigError(f"refused: {exc}", file=path) from None
    if not isinstance(data, dict):
        if isinstance(data, list):
            raise ConfigError(f"the top level must be a mapping of keys to values, not a list "
                              f"of {len(data)}", file=path)
        raise ConfigError("the top level must be a mapping of keys to values", file=path,
                          value=data, has_value=True)
    return data


def _loc_to_field(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _strip_tags(loc: tuple[Any, ...], data: Any) -> tuple[Any, ...]:
    """Drop the tags pydantic inserts in error locations, keeping the path in the
    data: a discriminated union's ``type`` (``tasks[0].pose.gain`` ->
    ``tasks[0].gain``), a union member's (``gain.constrained-float`` -> ``gain``,
    ``a_max.dict[str,float].x`` -> ``a_max.x``) and a validator's
    (``function-after[...]``).  A name that is not a key of the data where it
    stands is a tag, unless it ends the path (a missing field)."""
    out = []
    cur = data
    for i, part in enumerate(loc):
        if isinstance(part, str):
            if part.startswith("function-"):
                continue
            if isinstance(cur, dict):
                if part not in cur and (cur.get("type") == part or i < len(loc) - 1):
                    continue
            elif cur is not None:   # a name cannot index a list or a value: a tag
                continue
        out.append(part)
        try:
            cur = cur[part]
        except (KeyError, IndexError, TypeError):
            cur = None
    return tuple(out)


def validation_to_config_error(exc: ValidationError, file: str | Path | None,
                               data: Any = None) -> ConfigError:
    """Turn pydantic's first error into a ConfigError naming file, field and value."""
    err = exc.errors()[0]
    loc = _strip_tags(tuple(err.get("loc", ())), data)
    msg = err.get("msg", "invalid value")
    if err.get("type") == "extra_forbidden":
        msg = "unknown key"
    msg = msg.removeprefix("Value error, ")
    value = err.get("input")
    cause = (err.get("ctx") or {}).get("error")
    if isinstance(cause, FieldError):     # a cross-field check names its field
        loc, value = loc + cause.loc, cause.value
    if isinstance(value, BooleanInput):   # a boolean where a number belongs (wbc.config.base)
        msg, value = "expected a number, got a boolean", value.value
    # a union reports one error per member at one place: count places, not members
    more = len({_strip_tags(tuple(e.get("loc", ())), data) for e in exc.errors()}) - 1
    if more:
        msg += f" (and {more} more error{'s' if more > 1 else ''})"
    return ConfigError(msg, file=file, field=_loc_to_field(loc) or None,
                       value=value, has_value="input" in err or cause is not None)


def load_model(model: type[M], data: dict[str, Any] | str | Path,
               file: str | Path | None = None, context: dict[str, Any] | None = None) -> M:
    """Validate ``data`` (a mapping, or a YAML file path) against ``model``."""
    if isinstance(data, (str, Path)):
        file = data
        data = load_yaml(data)
    try:
        return model.model_validate(data, context=context)
    except ValidationError as exc:
        raise validation_to_config_error(exc, file, data) from None
