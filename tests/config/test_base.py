"""The one strict base of every configuration schema (wbc/config/base.py)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

import pytest
from pydantic import Field, ValidationError

from wbc.config.base import Strict
from wbc.config.loader import load_model
from wbc.errors import ConfigError


class Example(Strict):
    x: float = 1.0
    w: Annotated[float, Field(ge=0.0)] | Literal["beta"] = 1.0
    v: tuple[float, float, float] = (0.0, 0.0, 0.0)
    m: dict[str, float] = Field(default_factory=dict)
    flag: bool = False
    n: int = 3


@pytest.mark.parametrize("field", ["x", "w"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused(field: str, bad: float) -> None:
    with pytest.raises(ValidationError, match="finite number"):
        Example(**{field: bad})


def test_non_finite_numbers_inside_containers_are_refused() -> None:
    with pytest.raises(ValidationError, match="finite number"):
        Example(v=[0.0, math.nan, 0.0])
    with pytest.raises(ValidationError, match="finite number"):
        Example(m={"a": math.inf})


@pytest.mark.parametrize(("data", "field"), [({"x": True}, "x"), ({"w": False}, "w"),
                                           ({"n": True}, "n"), ({"v": [0, True, 0]}, "v[1]"),
                                           ({"m": {"a": True}}, "m.a")])
def test_a_boolean_is_not_a_number(data: dict, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_model(Example, data, file="c.yaml")
    assert info.value.field == field and "expected a number, got a boolean" in str(info.value)
    assert info.value.value in (True, False)


def test_booleans_numbers_and_strings_where_they_belong() -> None:
    e = Example(flag=True, x="1e-3", w="beta", n=2, v=[1, 2, 3])
    assert (e.flag, e.x, e.w, e.n, e.v) == (True, 1e-3, "beta", 2, (1.0, 2.0, 3.0))


def test_unknown_keys_are_refused_with_file_field_and_value(tmp_path) -> None:
    f = tmp_path / "c.yaml"
    f.write_text("x: 2.0\nxx: 3\n")
    with pytest.raises(ConfigError) as info:
        load_model(Example, f)
    assert info.value.field == "xx" and "unknown key" in str(info.value)
    assert str(f) in str(info.value)


def test_a_union_error_names_the_field_not_the_member() -> None:
    with pytest.raises(ConfigError) as info:
        load_model(Example, {"w": -1.0}, file="c.yaml")
    assert info.value.field == "w" and info.value.value == -1.0
    assert "more error" not in str(info.value)   # the union's members are one place


class Nested(Strict):
    path: list[tuple[float, float]] = []
    spans: list[list[float]] = []
    opts: dict[str, float | int | bool] = {}
    table: dict[str, list[float]] = {}


@pytest.mark.parametrize("data, field", [({"path": [[0.0, 1.0], [2.0, True]]}, "path[1][1]"),
                                         ({"spans": [[1.0], [False]]}, "spans[1][0]"),
                                         ({"table": {"a": [1.0, True]}}, "table.a[1]")])
def test_a_boolean_deep_in_lists_and_mappings_of_numbers_is_refused(data, field) -> None:
    """``waypoints: [[0, true, 0]]`` was read as [0, 1.0, 0] (one level was checked)."""
    with pytest.raises(ConfigError) as info:
        load_model(Nested, data, file="c.yaml")
    assert info.value.field == field and "expected a number, got a boolean" in str(info.value)


def test_a_boolean_stays_where_the_schema_admits_one() -> None:
    """``solver.settings: {verbose: true}`` (a mapping of numbers or booleans) was refused."""
    n = load_model(Nested, {"opts": {"verbose": True, "eps": 1e-9, "iters": 3}})
    assert n.opts == {"verbose": True, "eps": 1e-9, "iters": 3}
    assert n.opts["verbose"] is True


class Choice(Strict):
    condim: Literal[1, 3, 4, 6] = 4
    mode: Literal["a", "b"] | Literal[True] = "a"


def test_a_boolean_is_not_a_literal_number() -> None:
    """``condim: true`` matched ``Literal[1]`` (``True == 1``) and loaded as condim 1."""
    with pytest.raises(ConfigError) as info:
        load_model(Choice, {"condim": True}, file="c.yaml")
    assert info.value.field == "condim" and info.value.value is True
    assert load_model(Choice, {"condim": 3, "mode": True}).mode is True
