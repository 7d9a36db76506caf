"""The carry loop's stages in order: :class:`Stage` and :class:`Pipeline`.

A stage is anything with a ``name`` and ``__call__(tick)`` that reads the
fields of the :class:`~wbc.transport.tick.Tick` the stages before it wrote
and writes its own.  The :class:`Pipeline` calls its stages in order each tick
and stops early when one sets ``tick.stop``.  A new stage goes in by name::

    ctrl.pipeline.insert(MySupervisor(...), after="obstacles")

(docs/transport.md, "The loop's stages").
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Protocol, runtime_checkable

from wbc.transport.tick import Tick


@runtime_checkable
class Stage(Protocol):
    """One step of a tick (see the module docstring)."""

    #: the stage's name in its pipeline (unique there)
    name: str

    def __call__(self, tick: Tick) -> None:
        """Read the tick's fields of the stages before, write this stage's."""
        ...


class Pipeline:
    """Named stages called in order on each tick (see the module docstring)."""

    def __init__(self, stages: Sequence[Stage] = ()) -> None:
        self._stages: list[Stage] = []
        for s in stages:
            self.insert(s)

    @property
    def names(self) -> tuple[str, ...]:
        """The stages' names, in the order they run."""
        return tuple(s.name for s in self._stages)

    def __iter__(self) -> Iterator[Stage]:
        return iter(self._stages)

    def __len__(self) -> int:
        return len(self._stages)

    def __getitem__(self, name: str) -> Stage:
        return self._stages[self._index(name)]

    def _index(self, name: str) -> int:
        for i, s in enumerate(self._stages):
            if s.name == name:
                return i
        raise KeyError(f"no stage {name!r} in the pipeline; its stages: "
                       f"{', '.join(self.names) or 'none'}")

    def insert(self, stage: Stage, *, before: str | None = None,
               after: str | None = None) -> None:
        """Add ``stage`` before or after the stage of that name (at the end
        without either)."""
        if not isinstance(stage, Stage):
            raise TypeError(f"{stage!r} is not a stage: it needs a name and "
                            "__call__(tick)")
        if stage.name in self.names:
            raise ValueError(f"the pipeline already has a stage {stage.name!r}")
        if before is not None and after is not None:
            raise ValueError("give before= or after=, not both")
        if before is not None:
            i = self._index(before)
        elif after is not None:
            i = self._index(after) + 1
        else:
            i = len(self._stages)
        self._stages.insert(i, stage)

    def replace(self, name: str, stage: Stage) -> Stage:
        """Put ``stage`` in the place of the stage ``name``; returns the old one."""
        i = self._index(name)
        old = self._stages.pop(i)
        try:
            self.insert(stage, before=self._stages[i].name if i < len(self._stages) else None)
        except (TypeError, ValueError):
            self._stages.insert(i, old)
            raise
        return old

    def remove(self, name: str) -> Stage:
        """Take the stage ``name`` out; returns it."""
        return self._stages.pop(self._index(name))

    def __call__(self, tick: Tick) -> None:
        """Run the stages on ``tick`` in order, until one sets ``tick.stop``."""
        for stage in self._stages:
            stage(tick)
            if tick.stop is not None:
                return
