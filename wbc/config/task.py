"""The schema every task's configuration derives from (a stack YAML's
``levels[i].tasks[j]``).

A task type (:mod:`wbc.tasks.registry`) declares its own schema, a subclass of
:class:`TaskConfig` in the task's own module, with its parameters; the keys
every task has are here: ``type`` (the registered type name), ``name`` (how
the stack, the blend and the application find the task: default its type
name) and ``weight`` (a number >= 0, or the blend weights ``beta`` /
``1 - beta`` of (A28-A29)).
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field, field_validator

from wbc.config.base import Strict

#: a task's weight in its level: a number, or a blend weight of (A28-A29)
Weight = Annotated[float, Field(ge=0.0)] | Literal["beta", "1 - beta"]

#: a gain (1/s) or a row weight: finite, >= 0
NonNegative = Annotated[float, Field(ge=0.0)]
#: a strictly positive number (m, m/s, s, ...)
Positive = Annotated[float, Field(gt=0.0)]


def norm_weight(v: object) -> object:
    """``"1-beta"``, ``"1 - beta"`` and ``" beta"`` are the two blend weights."""
    if isinstance(v, str):
        s = v.replace(" ", "")
        if s == "beta":
            return "beta"
        if s == "1-beta":
            return "1 - beta"
        raise ValueError("weight must be a number >= 0, 'beta' or '1 - beta'")
    return v


class TaskConfig(Strict):
    """Keys every task has; a task type's schema adds its own (unknown keys are
    errors).  See the module docstring."""

    type: str
    name: str | None = Field(default=None, min_length=1)
    weight: Weight = 1.0

    @field_validator("weight", mode="before")
    @classmethod
    def _w(cls, v: object) -> object:
        return norm_weight(v)


class MaskedTaskConfig(TaskConfig):
    """A task with a fixed number of rows (``size``): ``gain`` (1/s, one value or
    one per row), ``mask`` (one boolean per row, false drops it; not all false)
    and ``axis_weights`` (one value or one per row, > 0); ``max_error`` (m, > 0,
    default 1): the norm the linear error is saturated to before the gain
    (a target 1e9 m away gives a bounded command toward it).  A task type's
    schema derives from it and sets ``size``."""

    size: ClassVar[int] = 6

    gain: NonNegative | list[NonNegative] = 5.0
    mask: list[bool] | None = None
    axis_weights: Positive | list[Positive] = 1.0
    #: the linear error's saturation (m): a target farther away asks
    #: ``gain * max_error`` toward it (wbc.tasks.base.saturate)
    max_error: Positive = 1.0

    @field_validator("gain", "axis_weights")
    @classmethod
    def _per_row(cls, v: float | list[float]) -> float | list[float]:
        return check_vector(v, (cls.size,), "this key")

    @field_validator("mask")
    @classmethod
    def _mask(cls, v: list[bool] | None) -> list[bool] | None:
        return check_mask(v, cls.size)


def unique_names(v: list[str] | str | None, what: str = "joints") -> list[str] | str | None:
    """``v`` when no name is listed twice (a string or None passes)."""
    if isinstance(v, list):
        dup = sorted({j for j in v if v.count(j) > 1})
        if dup:
            raise ValueError(f"{what} listed twice: {dup}")
    return v


def check_vector(v: float | list[float], sizes: tuple[int, ...], what: str
                 ) -> float | list[float]:
    """A scalar, or a list of one of ``sizes`` values (e.g. a gain for 1 or 6 rows)."""
    if isinstance(v, list) and len(v) not in sizes:
        n = " or ".join(str(s) for s in (1, *sizes))
        raise ValueError(f"{what} needs {n} values, got {len(v)}")
    return v


def check_mask(v: list[bool] | None, size: int) -> list[bool] | None:
    """A mask of ``size`` booleans (or 0/1) with at least one kept row."""
    if v is None:
        return v
    if len(v) != size:
        raise ValueError(f"mask needs {size} values (true/1: keep the row), got {len(v)}")
    if not any(v):
        raise ValueError("an all-zero mask leaves the task no row")
    return v
