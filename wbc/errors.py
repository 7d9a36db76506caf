"""Errors raised by wbc.  Every error says what was wrong and where."""

from __future__ import annotations

from pathlib import Path
from typing import Any


class WbcError(Exception):
    """Base class of every error wbc raises on purpose."""


class ConfigError(WbcError, ValueError):
    """A configuration or data file is wrong.

    Carries the file, the field (a dotted path such as ``levels[1].tasks[0].gain``,
    or a row/column for data files) and the offending value, so the message can
    say exactly what to fix.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        field: str | None = None,
        value: Any = None,
        has_value: bool | None = None,
    ) -> None:
        self.file = str(file) if file is not None else None
        self.field = field
        self.value = value
        self.reason = message
        show_value = has_value if has_value is not None else value is not None
        where = []
        if self.file:
            where.append(self.file)
        if field:
            where.append(f"field '{field}'")
        text = ": ".join([", ".join(where), message]) if where else message
        if show_value:
            text += f" (got {value!r})"
        super().__init__(text)


class NoSolutionFound(WbcError):
    """A QP of the stack could not be solved this tick.

    Raised by the solver; the controller turns it into a safe command (hold
    position) and reports it.  ``level`` is the 0-based priority level that
    failed, ``status`` the backend's own status string.
    """

    def __init__(self, message: str, *, level: int | None = None, status: str | None = None):
        self.level = level
        self.status = status
        super().__init__(message)
