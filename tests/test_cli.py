"""The command line: help, check, exit codes, readable errors."""

from __future__ import annotations

import pytest

from tests.conftest import ROOT
from wbc.cli import EXIT_BAD_INPUT, EXIT_OK, main


def test_help_lists_commands_with_examples(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for cmd in ("run", "bench", "check"):
        assert cmd in out
    with pytest.raises(SystemExit):
        main(["check", "--help"])
    assert "Example: wbc check" in capsys.readouterr().out


def test_check_accepts_the_shipped_files(capsys):
    files = [str(ROOT / "tasks" / "avoid.yaml"), str(ROOT / "robots" / "baxter.yaml")]
    assert main(["check", *files]) == EXIT_OK
    out = capsys.readouterr().out
    assert "ok (stack)" in out and "ok (robot)" in out


def test_check_reports_a_bad_file_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "tasks" / "avoid.yaml").read_text().replace("gain: 5.0", "gian: 5.0")
                   .replace("../robots", str(ROOT / "robots")))
    assert main(["check", str(bad)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(bad) in err and "levels[0].tasks[0].gian" in err and "unknown key" in err
    assert "Traceback" not in err


def test_unknown_bench_section_is_bad_input(capsys):
    assert main(["bench", "nope"]) == EXIT_BAD_INPUT
    assert "unknown bench section" in capsys.readouterr().err

