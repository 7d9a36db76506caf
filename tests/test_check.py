"""`wbc check`: every shipped configuration validates; bad files say what and where."""

from __future__ import annotations

import pytest

from tests.conftest import ROOT
from wbc.config.check import check_file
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


def test_a_perception_file_without_its_marker_key_is_recognised(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("voxel:\n  size: 0.02\n")
    assert check_file(f) == "perception"


def test_building_the_world_checks_the_initial_joints(tmp_path):
    """A q0 beyond a joint limit passes the schema; only the built world sees it."""
    text = (ROOT / "scenarios/default.yaml").read_text()
    assert "right_e1: 1.8352" in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("right_e1: 1.8352", "right_e1: 9.0")
                   .replace("../robots", str(ROOT / "robots")))
    assert check_file(bad) == "scenario"
    with pytest.raises(ConfigError) as exc:
        check_file(bad, build_world=True)
    assert str(bad) in str(exc.value) and "right_e1" in str(exc.value)
    assert check_file(ROOT / "scenarios/default.yaml", build_world=True) == "scenario, world built"
