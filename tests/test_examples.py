"""Every script in ``examples/`` runs, headless, and its printed outcomes hold.

The scripts are found by glob (``examples/[!_]*.py``), so a new example is
tested without an edit here.  Each runs in this process (``runpy``, as
``__main__``: no interpreter start-up and no second import of wbc per script)
with the arguments of its docstring's ``Test:`` line, if it has one (a
shorter run).  It must exit with status 0 (or return) and print at least one
``outcome: <what> = <value> <unit> <op> <bound>`` line (``examples/_common.py``'s
``check``); each such line is checked again here, so an example whose own
check were wrong, or silently skipped, still fails.
"""

from __future__ import annotations

import ast
import operator
import re
import runpy
import shlex
import sys

import pytest

from tests.conftest import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("[!_]*.py"))
OUTCOME = re.compile(r"^outcome: (?P<what>.+?) = (?P<value>\S+) (?:(?P<unit>\S+) )?"
                     r"(?P<op><=|>=|<|>) (?P<bound>\S+)$", re.M)
OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}


def test_there_are_examples():
    assert len(EXAMPLES) >= 10, [p.name for p in EXAMPLES]


def _test_args(path) -> list[str]:
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    m = re.search(r"^Test:\s*(.*)$", doc, re.M)
    return shlex.split(m.group(1)) if m else []


def parse_outcomes(out: str) -> list[tuple[str, float, str, float]]:
    """``(what, value, op, bound)`` of every outcome line of ``out``."""
    return [(m["what"], float(m["value"]), m["op"], float(m["bound"]))
            for m in OUTCOME.finditer(out)]


def test_outcome_lines_are_parsed_and_rechecked():
    out = "outcome: EE error = 3e-06 m < 0.0001\noutcome: beta = 1 >= 1\nnoise\n"
    assert parse_outcomes(out) == [("EE error", 3e-6, "<", 1e-4), ("beta", 1.0, ">=", 1.0)]
    assert not OPS["<"](*parse_outcomes("outcome: d = 0.2 m < 0.1")[0][1::2])


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_and_its_outcomes_hold(path, capsys, monkeypatch):
    args = _test_args(path)
    assert "--view" not in args
    monkeypatch.setattr(sys, "argv", [str(path), *args])
    monkeypatch.syspath_prepend(str(path.parent))
    monkeypatch.chdir(ROOT)
    try:
        runpy.run_path(str(path), run_name="__main__")
    except SystemExit as exc:        # check() exits 1 on a failed outcome
        assert exc.code in (None, 0), capsys.readouterr()
    out = capsys.readouterr().out
    outcomes = parse_outcomes(out)
    assert outcomes, f"{path.name} printed no outcome line:\n{out}"
    for what, value, op, bound in outcomes:
        assert OPS[op](value, bound), f"{path.name}: {what} = {value} is not {op} {bound}"
