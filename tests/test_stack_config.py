"""Declarative stacks: tasks/*.yaml load; bad files name file, field and value."""

from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT
from wbc.errors import ConfigError
from wbc.stack import load_stack

AVOID = yaml.safe_load((ROOT / "tasks" / "avoid.yaml").read_text())


def _write(tmp_path, data):
    data = copy.deepcopy(data)
    data["robot"] = str(ROOT / "robots" / "baxter.yaml")
    p = tmp_path / "stack.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("name", ["avoid.yaml", "basic.yaml"])
def test_shipped_stacks_load(name):
    stack = load_stack(ROOT / "tasks" / name)
    assert stack.pose is not None and stack.dt == 0.01


def test_avoid_is_the_papers_stack():
    stack = load_stack(ROOT / "tasks" / "avoid.yaml")
    assert len(stack.levels) == 2
    assert [type(wt.task).__name__ for wt in stack.levels[0]] == ["PoseTask"]
    weights = {type(wt.task).__name__: wt.weight for wt in stack.levels[1]}
    assert weights == {"RepulsionTask": "1 - beta", "PostureTask": "beta"}
    assert [type(lim).__name__ for lim in stack.limits] == ["JointPositionLimit",
                                                             "JointVelocityLimit"]


def _case(path, value):
    def apply(d):
        cur = d
        for p in path[:-1]:
            cur = cur[p]
        if value is _DEL:
            del cur[path[-1]]
        else:
            cur[path[-1]] = value
        return d
    return apply


_DEL = object()

CASES = [
    # (change, field, value, words in the message)
    (_case(["levels", 0, "tasks", 0, "gian"], 5.0), "levels[0].tasks[0].gian", 5.0, "unknown key"),
    (_case(["levels", 0, "tasks", 0, "gain"], "fast"), "levels[0].tasks[0].gain", "fast",
     "number"),
    (_case(["levels", 1, "tasks", 1, "joints"], ["right_s1", "right_elbow"]),
     "levels[1].tasks[1].joints[1]", "right_elbow", "not a controlled joint"),
    (_case(["levels", 0, "tasks", 0, "frame"], "right_hand_tip"), "levels[0].tasks[0].frame",
     "right_hand_tip", "frame"),
    (_case(["levels", 1, "tasks"], []), "levels[1].tasks", [], "at least 1"),
    (_case(["levels", 1, "tasks", 0, "weight"], "2 beta"), "levels[1].tasks[0].weight", "2 beta",
     "beta"),
    (_case(["levels", 1, "tasks", 0, "L_min"], 0.5), "levels[1].tasks[0]", None, "L_min"),
    (_case(["levels", 1, "tasks", 0, "type"], "avoid"), "levels[1].tasks[0]", None, "type"),
    (_case(["levels", 1, "tasks", 0, "links"], ["right_elbow"]), "levels[1].tasks[0].links[0]",
     "right_elbow", "no capsule"),
    (_case(["solver", "backend"], "cplex"), "solver.backend", "cplex", "not installed"),
    (_case(["dt"], -0.01), "dt", -0.01, "greater than 0"),
    (_case(["constraints", 1, "scale"], 2.0), "constraints[1].scale", 2.0, "less than or equal"),
    (_case(["levels"], []), "levels", [], "at least 1"),
]


@pytest.mark.parametrize("change, field, value, words", CASES)
def test_bad_stack_names_file_field_and_value(tmp_path, change, field, value, words):
    path = _write(tmp_path, change(copy.deepcopy(AVOID)))
    with pytest.raises(ConfigError) as exc:
        load_stack(path)
    err = exc.value
    msg = str(err)
    assert err.file == str(path) and str(path) in msg
    assert err.field is not None and err.field.startswith(field), (err.field, msg)
    if value is not None:
        assert err.value == value and repr(value) in msg
    assert words.lower() in msg.lower(), msg


def test_beta_weight_without_a_repulsion_task(tmp_path):
    data = copy.deepcopy(AVOID)
    del data["levels"][1]["tasks"][0]
    del data["blend"]   # the blend section names the repulsion task: see below
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError, match=r"levels\[1\]\.tasks\[0\]\.weight.*repulsion"):
        load_stack(path)


def test_missing_robot_file(tmp_path):
    data = copy.deepcopy(AVOID)
    p = tmp_path / "s.yaml"
    data["robot"] = "nowhere/robot.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="field 'robot'.*not found"):
        load_stack(p)


def test_not_yaml(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("levels: [\n")
    with pytest.raises(ConfigError, match="not valid YAML at line"):
        load_stack(p)


# issue 16: non-finite values, booleans for numbers, duplicates, unknown settings
BAD_VALUES = [
    (["levels", 0, "tasks", 0, "gain"], math.inf, "levels[0].tasks[0].gain", "finite"),
    (["levels", 1, "tasks", 0, "weight"], math.inf, "levels[1].tasks[0].weight", "finite"),
    (["levels", 1, "tasks", 0, "L_max"], math.inf, "levels[1].tasks[0].L_max", "finite"),
    (["levels", 1, "tasks", 0, "v_max"], -math.inf, "levels[1].tasks[0].v_max", "finite"),
    (["levels", 1, "tasks", 1, "reference"], {"right_s1": math.nan},
     "levels[1].tasks[1].reference.right_s1", "finite"),
    (["dt"], True, "dt", "boolean"),
    (["levels", 1, "tasks", 1, "joints"], ["right_s1", "right_e1", "right_s1"],
     "levels[1].tasks[1].joints", "listed twice"),
    (["solver", "settings"], {"eps_abss": 1e-9}, "solver.settings.eps_abss", "unknown"),
    (["blend", "tasks"], ["repulsoin"], "blend.tasks[0]", "close matches: repulsion"),
    (["blend", "tasks"], ["posture"], "blend.tasks[0]", "gives β no thresholds"),
    (["levels", 0, "tasks", 0, "mask"], [0, 0, 0, 0, 0, 0], "levels[0].tasks[0].mask",
     "all-zero mask"),
    (["levels", 0, "tasks", 0, "name"], "posture", "levels[1].tasks[1].name", "two tasks"),
]


@pytest.mark.parametrize("path, value, field, words", BAD_VALUES)
def test_bad_values_name_file_field_and_value(tmp_path, path, value, field, words):
    data = _case(path, value)(copy.deepcopy(AVOID))
    p = _write(tmp_path, data)
    with pytest.raises(ConfigError) as exc:
        load_stack(p)
    err, msg = exc.value, str(exc.value)
    assert err.file == str(p) and str(p) in msg
    assert err.field == field, (err.field, msg)
    assert words in msg, msg


def test_per_is_gone():
    """``per:`` (the pairs per link or capsule) was never read by the stack: the
    caller computes the pairs (``closest_pairs(per=...)``, the perception's
    ``distance.per``); it is an unknown key now."""
    data = copy.deepcopy(AVOID)
    data["levels"][1]["tasks"][0]["per"] = "link"
    with pytest.raises(ConfigError, match="unknown key"):
        load_stack(_write(Path(tempfile.mkdtemp()), data))
