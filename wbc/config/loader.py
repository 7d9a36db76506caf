"""Load YAML files into pydantic models with errors that name file, field and value."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from wbc.config.base import BooleanInput
from wbc.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``; a missing file or bad YAML is a ConfigError."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("file not found", file=path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", exc)
        raise ConfigError(f"not valid YAML{where}: {problem}", file=path) from None
    if not isinstance(data, dict):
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
    if isinstance(value, BooleanInput):   # a boolean where a number belongs (wbc.config.base)
        msg, value = "expected a number, got a boolean", value.value
    # a union reports one error per member at one place: count places, not members
    more = len({_strip_tags(tuple(e.get("loc", ())), data) for e in exc.errors()}) - 1
    if more:
        msg += f" (and {more} more error{'s' if more > 1 else ''})"
    return ConfigError(msg, file=file, field=_loc_to_field(loc) or None,
                       value=value, has_value="input" in err)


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
