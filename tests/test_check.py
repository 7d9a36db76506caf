"""`wbc check`: every shipped configuration validates; bad files say what and where.

Checking a file is loading it as a run does (:mod:`wbc.config.check`): a
scenario builds its world, a perception config its pipeline against the robot.
"""

from __future__ import annotations

import pytest

from tests.conftest import ROOT
from wbc.cli import EXIT_BAD_INPUT, main
from wbc.config.check import KINDS, check_file, kind_of
from wbc.errors import ConfigError

SHIPPED = [("tasks/avoid.yaml", "stack"), ("tasks/basic.yaml", "stack"),
           ("tasks/carry.yaml", "stack"), ("tasks/both_arms.yaml", "stack"),
           ("tasks/humanoid.yaml", "stack"), ("robots/baxter.yaml", "robot"),
           ("robots/baxter_both_arms.yaml", "robot"), ("robots/talos.yaml", "robot"),
           ("scenarios/default.yaml", "scenario"),
           ("tasks/perception.yaml", "perception")]


@pytest.mark.parametrize("path, kind", SHIPPED)
def test_shipped_files_validate(path, kind):
    assert check_file(ROOT / path) == kind


@pytest.mark.parametrize("path, old, new, field", [
    ("scenarios/default.yaml", "  mass: 1.0", "  mass: heavy", "box.mass"),
    ("tasks/perception.yaml", "\nvoxel:", "\nvoxl:", "voxl"),
])
def test_bad_files_name_the_field(tmp_path, path, old, new, field):
    text = (ROOT / path).read_text()
    assert old in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(old, new, 1).replace("../robots", str(ROOT / "robots")))
    with pytest.raises(ConfigError) as exc:
        check_file(bad)
    assert exc.value.field == field and str(bad) in str(exc.value)


def test_unknown_kind(tmp_path):
    f = tmp_path / "x.yaml"
    f.write_text("hello: 1\n")
    with pytest.raises(ConfigError, match="cannot tell what this file is"):
        check_file(f)


def test_a_file_without_its_marker_key_is_told_by_its_schema(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("voxel:\n  size: 0.02\n")
    assert check_file(f) == "perception"
    # keys of several kinds' schemas (a stack's and a scenario's 'robot'): not told
    with pytest.raises(ConfigError, match="cannot tell"):
        kind_of({"robot": "x.yaml"}, f)
    assert kind_of({"robot": "x.yaml", "dt": 0.01}, f) == "stack"
    assert set(KINDS) >= {"stack", "robot", "scenario", "perception"}


def test_checking_a_scenario_builds_its_world(tmp_path):
    """A q0 beyond a joint limit passes the schema; only the built world sees it."""
    text = (ROOT / "scenarios/default.yaml").read_text()
    assert "right_e1: 1.8352" in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("right_e1: 1.8352", "right_e1: 9.0")
                   .replace("../robots", str(ROOT / "robots")))
    with pytest.raises(ConfigError) as exc:
        check_file(bad)
    assert exc.value.file == str(bad) and exc.value.field == "robot.q0.right_e1"
    assert exc.value.value == 9.0


# ------------------------------------------------- issue 16: what load rejects, check rejects
@pytest.mark.parametrize("text, field, value", [
    ("static:\n  - {frame: ee, half_extents: [0.1, 0.1, 0.1]}\n", "static[0].frame", "ee"),
    ("exclusion:\n  regions:\n    - {frame: nowhere, half_extents: [0.1, 0.1, 0.1]}\n",
     "exclusion.regions[0].frame", "nowhere"),
    ("self_filter:\n  body:\n    no_link:\n      - {a: [0, 0, 0], b: [0, 0, 0.1], radius: 0.1}\n",
     "self_filter.body.no_link", "no_link"),
    ("roi: {max_distance: 0.2}\ndistance: {max_distance: 0.4}\n", "roi.max_distance", 0.2),
])
def test_check_rejects_the_perception_files_load_perception_rejects(tmp_path, baxter, capsys,
                                                                    text, field, value):
    from wbc.perception.pipeline import load_perception

    f = tmp_path / "perception.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as loaded:
        load_perception(f, baxter)
    assert (loaded.value.field, loaded.value.value) == (field, value)
    with pytest.raises(ConfigError) as checked:
        check_file(f)
    assert (checked.value.file, checked.value.field, checked.value.value) == (str(f), field,
                                                                            value)
    assert main(["check", str(f)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert str(f) in err and field in err and repr(value) in err


def test_check_names_frames_of_the_robot_it_is_told(tmp_path, capsys):
    """A perception config names frames of one robot: ``--robot`` says which."""
    f = tmp_path / "perception.yaml"
    f.write_text("exclusion:\n  regions:\n"
                 "    - {frame: right_upper_elbow, half_extents: [0.1, 0.1, 0.1]}\n")
    assert check_file(f, robot=ROOT / "robots" / "baxter.yaml") == "perception"
    missing = tmp_path / "no_robot.yaml"
    with pytest.raises(ConfigError, match="file not found") as e:
        check_file(f, robot=missing)
    assert e.value.file == str(missing)
    assert main(["check", "--robot", str(missing), str(f)]) == EXIT_BAD_INPUT
    assert str(missing) in capsys.readouterr().err


def test_the_carry_loops_settings_are_one_more_kind(tmp_path):
    """Adding a kind is one entry of KINDS: the carry loop's settings."""
    f = tmp_path / "carry.yaml"
    f.write_text("rate: 50.0\nintegrate: measured\n")
    assert check_file(f) == "carry"
    f.write_text("sag_gain: 5.0\ngrasp_gain: 2.0\n")
    with pytest.raises(ConfigError) as e:
        check_file(f)
    assert (e.value.file, e.value.field, e.value.value) == (str(f), "grasp_gain", 2.0)
