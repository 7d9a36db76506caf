"""The command line: help, check, exit codes, readable errors."""

from __future__ import annotations

import pytest
import yaml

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
    # the shipped stack with its first task's "gain" misspelt, whatever its value
    doc = yaml.safe_load((ROOT / "tasks" / "avoid.yaml").read_text())
    doc["robot"] = str(ROOT / "robots" / "baxter.yaml")
    task = doc["levels"][0]["tasks"][0]
    task["gian"] = task.pop("gain")
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert main(["check", str(bad)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(bad) in err and "levels[0].tasks[0].gian" in err and "unknown key" in err
    assert "Traceback" not in err


def test_unknown_bench_section_is_bad_input(capsys):
    assert main(["bench", "nope"]) == EXIT_BAD_INPUT
    assert "unknown bench section" in capsys.readouterr().err



# ------------------------------------------------------------ help, check, errors
def test_every_command_says_what_it_does_with_an_example(capsys):
    from wbc.cli import _COMMANDS

    with pytest.raises(SystemExit):
        main(["--help"])
    top = capsys.readouterr().out
    assert "exit codes:" in top and "130" in top and "examples:" in top
    for name in _COMMANDS:
        assert f"\n  {name} " in top
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0
        text = capsys.readouterr().out
        assert "Example" in text and f"wbc {name}" in text.split("Example", 1)[1]
        assert "exit codes:" in text
    for name in ("run", "experiment"):
        main_help = _help(name, capsys)
        assert "--view" in main_help and "--record FILE.html" in main_help


def _help(name, capsys) -> str:
    with pytest.raises(SystemExit):
        main([name, "--help"])
    return capsys.readouterr().out


def test_check_validates_scenarios_and_perception_configs(capsys):
    files = [ROOT / "scenarios" / "default.yaml", ROOT / "tasks" / "perception.yaml"]
    assert main(["check", *map(str, files)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "default.yaml: ok (scenario, world built)" in out
    assert "perception.yaml: ok (perception)" in out


def test_check_catches_what_only_the_world_knows(tmp_path, capsys):
    text = (ROOT / "scenarios" / "default.yaml").read_text().replace(
        "../robots", str(ROOT / "robots"))
    bad_joint = tmp_path / "bad_joint.yaml"
    bad_joint.write_text(text.replace("right_s0: -0.4604", "right_sX: -0.4604"))
    bad_limit = tmp_path / "bad_limit.yaml"
    bad_limit.write_text(text.replace("right_e1: 1.8352", "right_e1: 4.0"))
    good = tmp_path / "good.yaml"
    good.write_text(text)
    assert main(["check", str(bad_joint), str(good), str(bad_limit)]) == EXIT_BAD_INPUT
    cap = capsys.readouterr()
    assert f"{good}: ok (scenario" in cap.out
    err = cap.err.strip().splitlines()
    assert len(err) == 2                                     # one line per bad file
    assert str(bad_joint) in err[0] and "robot.q0.right_sX" in err[0]
    assert str(bad_limit) in err[1] and "outside the joint limits" in err[1]


def test_debug_after_the_command_shows_the_traceback(tmp_path):
    from wbc.errors import ConfigError

    bad = tmp_path / "bad.yaml"
    bad.write_text("levels: 3\n")
    with pytest.raises(ConfigError):
        main(["check", "--debug", str(bad)])
    with pytest.raises(ConfigError):
        main(["--debug", "check", str(bad)])


def test_an_internal_error_is_one_line_that_says_to_use_debug(monkeypatch, capsys):
    import wbc.cli as cli

    def boom(args):
        raise RuntimeError("something broke\nacross two lines")

    help_, ex, add, _, desc = cli._COMMANDS["report"]
    monkeypatch.setitem(cli._COMMANDS, "report", (help_, ex, add, boom, desc))
    assert main(["report", "x"]) == cli.EXIT_INTERNAL
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "RuntimeError: something broke; across two lines" in err and "--debug" in err
    with pytest.raises(RuntimeError):
        main(["report", "x", "--debug"])


def test_the_partner_list_takes_seeds_and_ranges_and_names_a_bad_one(capsys):
    from wbc.cli import _partner_list

    assert _partner_list("1-4") == [1, 2, 3, 4]
    assert _partner_list("1,3,7-9,3") == [1, 3, 7, 8, 9]
    for bad in ("4-1", "1,,2", "a", "1-"):
        with pytest.raises(SystemExit):
            main(["experiment", "force-control", "--out", "x", "--partners", bad])
        assert f"bad partner list {bad!r}" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["experiment", "force-control", "--out", "x", "--seed", "1", "--partners", "1-2"])
    assert "not allowed with" in capsys.readouterr().err
