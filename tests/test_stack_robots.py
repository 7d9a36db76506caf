"""Stacks on other robots from their YAML: the floating-base humanoid
(tasks/humanoid.yaml), both Baxter arms holding a box (tasks/both_arms.yaml),
a robot with a continuous joint; their bad input."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest
import yaml

from tests.conftest import ROOT
from tests.robot.models import toy_yaml
from wbc import ConfigError, load_stack

HUMANOID = yaml.safe_load((ROOT / "tasks" / "humanoid.yaml").read_text())
BOTH = yaml.safe_load((ROOT / "tasks" / "both_arms.yaml").read_text())


def _write(tmp_path, data, robot):
    data = copy.deepcopy(data)
    data["robot"] = str(robot)
    p = tmp_path / "stack.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_the_humanoid_reaches_with_both_feet_fixed():
    stack = load_stack(ROOT / "tasks" / "humanoid.yaml")
    robot = stack.robot
    q = robot.neutral()
    robot.update(q)
    hand = stack.task("hand")
    hand.set_target(robot.frame_pose(robot.frame_id("right_hand")).translation
                    + [0.15, -0.1, 0.2])
    lo, hi = robot.limits.q_min, robot.limits.q_max
    for _ in range(250):
        cmd = stack.step(q)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        assert np.all(robot.dof_positions(q) >= lo) and np.all(robot.dof_positions(q) <= hi)
    robot.update(q)
    np.testing.assert_allclose(hand.compute_error(robot), 0.0, atol=1e-5)
    for name in ("left_foot", "right_foot", "com"):
        np.testing.assert_allclose(stack.task(name).compute_error(robot), 0.0, atol=1e-7)
    assert np.abs(q[:3] - robot.neutral()[:3]).max() > 0.005    # the base moved


def test_both_arms_carry_the_box_and_keep_the_grip():
    stack = load_stack(ROOT / "tasks" / "both_arms.yaml")
    robot = stack.robot
    q = robot.neutral()
    robot.update(q)
    box = stack.task("box")
    M = pin.SE3(robot.frame_pose(robot.frame_id("right_hand")))
    M.translation = M.translation + [0.05, 0.05, 0.1]
    box.set_target(M)
    for _ in range(250):
        cmd = stack.step(q)
        assert cmd.ok, cmd.message
        q = cmd.q_target
    robot.update(q)
    np.testing.assert_allclose(box.compute_error(robot), 0.0, atol=1e-5)
    np.testing.assert_allclose(stack.task("grip").compute_error(robot), 0.0, atol=1e-6)


def test_a_continuous_joint_in_a_stack_yaml(tmp_path):
    robot = toy_yaml(tmp_path)
    data = {"robot": str(robot), "levels": [
        {"tasks": [{"type": "posture", "joints": ["j1", "j2"], "reference": {"j2": -3.0},
                    "gain": 4.0}]}],
        "constraints": [{"type": "joint_position"}, {"type": "joint_velocity"}]}
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data))
    stack = load_stack(p)
    q = stack.robot.neutral()      # j2 at 2.5 rad
    for _ in range(400):
        cmd = stack.step(q)
        assert cmd.ok
        q = cmd.q_target
    assert np.arctan2(q[2], q[1]) == pytest.approx(-3.0, abs=1e-5)


@pytest.mark.parametrize("data, robot, path, value, field, words", [
    (BOTH, "baxter_both_arms.yaml", ["levels", 1, "tasks", 0, "root"], "left_hand",
     "levels[1].tasks[0].root", "relative to itself"),
    (BOTH, "baxter_both_arms.yaml", ["levels", 1, "tasks", 1, "frame"], "rigth_hand",
     "levels[1].tasks[1].frame", "close matches: right_hand"),
    (BOTH, "baxter_both_arms.yaml", ["levels", 0, "tasks", 0, "groups"],
     [["left_wrist"], ["right_wirst"]], "levels[0].tasks[0].groups[0][0][1]", "no capsule"),
    (HUMANOID, "talos.yaml", ["constraints"],
     [{"type": "joint_acceleration", "a_max": {"root_joint": 1.0}}],
     "constraints[0].a_max.root_joint", "floating base"),
    (HUMANOID, "talos.yaml", ["levels", 1, "tasks", 0, "mask"], [False, False, False],
     "levels[1].tasks[0].mask", "all-zero"),
])
def test_bad_input_names_file_field_and_value(tmp_path, data, robot, path, value, field, words):
    d = copy.deepcopy(data)
    cur = d
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = value
    p = _write(tmp_path, d, ROOT / "robots" / robot)
    with pytest.raises(ConfigError) as exc:
        load_stack(p)
    err = exc.value
    assert err.file == str(p) and err.field == field, (err.field, str(err))
    assert words in str(err), str(err)
