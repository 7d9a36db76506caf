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
    assert "default.yaml: ok (scenario)" in out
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


def test_debug_after_the_command_shows_the_traceback_and_keeps_the_exit_code(tmp_path,
                                                                             capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("levels: 3\n")
    for argv in (["check", "--debug", str(bad)], ["--debug", "check", str(bad)]):
        assert main(argv) == EXIT_BAD_INPUT          # not Python's 1 ("a target failed")
        err = capsys.readouterr().err
        assert "Traceback" in err and "ConfigError" in err and str(bad) in err
    good = ROOT / "tasks" / "avoid.yaml"
    assert main(["check", "--debug", str(good)]) == EXIT_OK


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
    assert main(["report", "x", "--debug"]) == cli.EXIT_INTERNAL
    assert "Traceback" in capsys.readouterr().err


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


# ---------------------------------------------------- bad arguments (issue 16)
@pytest.mark.parametrize("argv, words", [
    (["run", "--duration", "inf"], "argument --duration: must be a finite number of seconds"),
    (["run", "--duration", "nan"], "argument --duration: must be a finite number of seconds"),
    (["run", "--duration", "-1"], "argument --duration: must be a finite number of seconds"),
    (["experiment", "force-control", "--out", "x", "--seed", "-3"],
     "argument --seed: must be an integer >= 0, got '-3'"),
    (["sweep", "s.yaml", "--out", "x", "--workers", "0"], "argument --workers"),
])
def test_a_bad_argument_is_exit_2_naming_it(argv, words, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == EXIT_BAD_INPUT
    assert words in capsys.readouterr().err


def test_a_duration_that_ends_before_the_carry_is_refused_before_teaching(tmp_path, capsys,
                                                                          monkeypatch):
    import wbc.transport.experiments as E

    def no(*a, **k):
        raise AssertionError("taught although the duration is wrong")

    monkeypatch.setattr(E, "learn_from_teaching", no)
    assert main(["run", "--duration", "1e-6", "--out", str(tmp_path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "--duration 1e-06 s" in err and "carry.start_time" in err


def test_the_main_job_exits_1_when_the_box_was_dropped(tmp_path, monkeypatch, capsys):
    from types import SimpleNamespace

    import wbc.transport.experiments as E
    import wbc.transport.figures as F
    from wbc.cli import EXIT_FAILED

    stage = SimpleNamespace(learned_task=SimpleNamespace(force_goal=10.0))
    met = {"force_err_max_N": 9.0, "force_err_rms_N": 3.0, "ee_dev_max_m": 0.01,
           "min_obstacle_dist_m": 0.2, "dropped": True, "crushed": False, "collisions": 0,
           "qp_failures": 0}
    monkeypatch.setattr(E, "learn_from_teaching", lambda *a, **k: (stage, [1, 2, 3, 4]))
    monkeypatch.setattr(E, "carry", lambda *a, **k: None)
    monkeypatch.setattr(E, "metrics", lambda run: dict(met))
    monkeypatch.setattr(F, "experiment_figures", lambda *a: [])
    assert main(["run", "--out", str(tmp_path / "r")]) == EXIT_FAILED
    cap = capsys.readouterr()
    assert "dropped" in cap.out and "target failed: the box was dropped" in cap.err
    met["dropped"] = False
    assert main(["run", "--out", str(tmp_path / "r")]) == EXIT_BAD_INPUT   # holds results
    assert "--force" in capsys.readouterr().err
    assert main(["run", "--out", str(tmp_path / "r"), "--force"]) == EXIT_OK
