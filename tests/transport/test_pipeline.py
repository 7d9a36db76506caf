"""Named stages in order (wbc.transport.pipeline)."""

from __future__ import annotations

import pytest

from wbc.transport.pipeline import Pipeline
from wbc.transport.tick import Tick


class Mark:
    """A stage that notes its name on the tick; stops the run if asked to."""

    def __init__(self, name: str, stop: bool = False) -> None:
        self.name, self.stop = name, stop

    def __call__(self, tick: Tick) -> None:
        tick.messages.append(self.name)
        if self.stop:
            tick.stop = f"{self.name} stopped"


def _run(p: Pipeline) -> list[str]:
    tick = Tick(0, 1, 0.0, 0.0)
    p(tick)
    return tick.messages


def test_stages_run_in_order_and_go_in_by_name():
    p = Pipeline([Mark("sense"), Mark("stack"), Mark("log")])
    p.insert(Mark("supervisor"), before="stack")
    p.insert(Mark("lift"), after="sense")
    p.insert(Mark("tail"))
    assert p.names == ("sense", "lift", "supervisor", "stack", "log", "tail")
    assert _run(p) == list(p.names) and len(p) == 6
    assert p["stack"].name == "stack"
    old = p.replace("supervisor", Mark("other"))
    assert old.name == "supervisor" and p.names[2] == "other"
    assert p.remove("tail").name == "tail" and p.names[-1] == "log"
    assert p.replace("log", Mark("log2")).name == "log" and p.names[-1] == "log2"


def test_a_stage_that_stops_ends_the_tick():
    p = Pipeline([Mark("a"), Mark("b", stop=True), Mark("c")])
    tick = Tick(0, 1, 0.0, 0.0)
    p(tick)
    assert tick.messages == ["a", "b"] and tick.stop == "b stopped"


def test_bad_insertions_are_clear_errors():
    p = Pipeline([Mark("sense"), Mark("log")])
    with pytest.raises(KeyError, match="no stage 'force'.*sense, log"):
        p.insert(Mark("x"), after="force")
    with pytest.raises(ValueError, match="already has a stage 'log'"):
        p.insert(Mark("log"))
    with pytest.raises(ValueError, match="not both"):
        p.insert(Mark("x"), before="log", after="sense")
    with pytest.raises(TypeError, match="not a stage"):
        p.insert(lambda tick: None)
    with pytest.raises(ValueError, match="already has a stage 'sense'"):
        p.replace("log", Mark("sense"))
    assert p.names == ("sense", "log")                   # unchanged by the refusals
