"""The loader (wbc/config/loader.py): hostile YAML is refused fast; a cross-field
check names its field (issue 16)."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable

import pytest
from pydantic import model_validator

from wbc.config.base import FieldError, Strict
from wbc.config.loader import MAX_DEPTH, MAX_VALUES, load_model, load_yaml
from wbc.errors import ConfigError


def within(seconds: float, fn: Callable[[], object]) -> BaseException | None:
    """Run ``fn`` in a forked child and return the exception it raised (None if
    none); fail if it still runs after ``seconds`` (a hang in pydantic's or
    PyYAML's C code is not interrupted by a signal, a child can be killed)."""
    ctx = multiprocessing.get_context("fork")
    out, into = ctx.Pipe(duplex=False)

    def child() -> None:
        try:
            fn()
            into.send(None)
        except BaseException as exc:  # noqa: BLE001 - sent back to the test
            into.send(exc)

    proc = ctx.Process(target=child)
    proc.start()
    got = out.recv() if out.poll(seconds) else TimeoutError
    proc.join(1.0)
    if proc.is_alive():
        proc.kill()
        proc.join()
    assert got is not TimeoutError, f"still running after {seconds} s"
    return got


def laughs(levels: int, top: str = "box") -> str:
    """The "billion laughs" bomb: 9**levels strings from a few hundred bytes."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines + [f"{top}: *l{levels - 1}"]) + "\n"


@pytest.mark.parametrize("kind", ["scenario", "perception"])
def test_a_yaml_alias_bomb_is_refused_at_once(tmp_path, kind):
    """9^9 = 387 million strings in 600 bytes kept `wbc check` at 100 % CPU for
    over 60 s; aliases are counted expanded before anything is built."""
    from wbc.config.check import check_file

    f = tmp_path / "bomb.yaml"
    f.write_text(laughs(9, "box" if kind == "scenario" else "voxel"))
    assert f.stat().st_size < 1000
    err = within(30, lambda: check_file(f))
    assert isinstance(err, ConfigError) and err.file == str(f)
    assert f"more than {MAX_VALUES} values" in str(err)


def test_aliases_within_the_bound_are_kept(tmp_path):
    f = tmp_path / "ok.yaml"
    f.write_text(laughs(3, "x"))                          # 9^3 = 729 strings: fine
    data = load_yaml(f)
    assert len(data["x"]) == 9 and len(data["x"][0][0]) == 9


def test_an_alias_to_itself_and_deep_nesting_are_refused(tmp_path):
    f = tmp_path / "self.yaml"
    f.write_text("a: &a [1, *a]\n")
    err = within(30, lambda: load_yaml(f))
    assert isinstance(err, ConfigError) and "refers to a node that contains it" in str(err)
    f.write_text("a: " + "[" * MAX_DEPTH + "]" * MAX_DEPTH + "\n")
    with pytest.raises(ConfigError, match=f"nested more than {MAX_DEPTH}"):
        load_yaml(f)
    f.write_text("a: " + "[" * (MAX_DEPTH - 2) + "]" * (MAX_DEPTH - 2) + "\n")
    x, depth = load_yaml(f)["a"], 1
    while x:
        x, depth = x[0], depth + 1
    assert x == [] and depth == MAX_DEPTH - 2


def test_an_oversized_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    import wbc.config.loader as loader

    monkeypatch.setattr(loader, "MAX_BYTES", 100)
    f = tmp_path / "big.yaml"
    f.write_text("a: " + "1" * 200 + "\n")
    with pytest.raises(ConfigError, match="too large for a configuration file"):
        load_yaml(f)


class Span(Strict):
    start: float = 0.0
    end: float = 1.0

    @model_validator(mode="after")
    def _order(self) -> Span:
        if not self.start < self.end:
            raise FieldError(f"must come before end ({self.end})", ("start",), self.start)
        return self


class Plan(Strict):
    spans: list[Span] = []


def test_a_cross_field_check_names_its_field_and_value():
    with pytest.raises(ConfigError) as e:
        load_model(Plan, {"spans": [{"start": 0.0}, {"start": 3.0, "end": 2.0}]}, file="p.yaml")
    err = e.value
    assert (err.file, err.field, err.value) == ("p.yaml", "spans[1].start", 3.0)
    assert "must come before end (2.0)" in str(err) and "(got 3.0)" in str(err)
    # a field left to its default is named all the same
    with pytest.raises(ConfigError) as e:
        load_model(Plan, {"spans": [{"end": -1.0}]})
    assert (e.value.field, e.value.value) == ("spans[0].start", 0.0)
