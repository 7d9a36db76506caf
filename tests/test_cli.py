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


def test_main_job_runs_and_reports(tmp_path, capsys):
    """`wbc run` (the README's first command) on a short default scenario."""
    import json

    out = tmp_path / "run"
    assert main(["run", "--duration", "8", "--out", str(out)]) == EXIT_OK
    text = capsys.readouterr().out
    assert "EE deviation" in text and "closest robot-obstacle distance" in text
    m = json.loads((out / "metrics.json").read_text())
    assert m["qp_failures"] == 0
    assert m["joint_limit_violations"] == 0 and m["velocity_limit_violations"] == 0
    assert m["ee_dev_max_m"] < 5e-3          # the hand keeps its path
    assert m["beta_min"] < 0.5               # the obstacle did come near
    assert m["posture_gap_max_rad"] > 0.05   # and the posture gave way
    for f in ("joints.png", "distance_beta.png", "log.npz"):
        assert (out / f).stat().st_size > 0
