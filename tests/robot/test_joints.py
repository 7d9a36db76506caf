"""Any joint pinocchio builds: continuous joints (nq != nv), a floating base,
several frames or none, both Baxter arms; joint limits on every joint with a range."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import yaml

from tests.robot.models import robot_file, toy_yaml
from wbc import ConfigError, load_robot


def test_continuous_joints_are_controlled_with_their_cos_sin_pair(tmp_path):
    robot = load_robot(toy_yaml(tmp_path))
    assert (robot.nq, robot.nv) == (5, 4) and not robot.euclidean
    assert robot.joints["j2"].kind == "JointModelRUBY" and not robot.joints["j2"].bounded
    q = robot.neutral()
    j2 = robot.joints["j2"]
    np.testing.assert_allclose(q[j2.idx_q:j2.idx_q + 2], [math.cos(2.5), math.sin(2.5)])
    # no position range on the continuous joint; the others keep the URDF's
    assert np.isinf(robot.limits.q_min[j2.idx_v]) and np.isinf(robot.limits.q_max[j2.idx_v])
    np.testing.assert_allclose(robot.limits.q_max[[0, 2, 3]], [2.0, 0.2, 1.5])
    # integration on the manifold keeps (cos, sin) a unit pair
    v = np.array([0.0, 1.0, 0.0, 0.0])
    q2 = robot.integrate(q, v)
    np.testing.assert_allclose(q2[j2.idx_q:j2.idx_q + 2], [math.cos(3.5), math.sin(3.5)])
    np.testing.assert_allclose(robot.difference(q, q2), v, atol=1e-12)


def test_a_locked_continuous_joint_sits_at_its_angle(tmp_path):
    """The angle fills the (cos, sin) pair (it used to land in the cos slot)."""
    robot = load_robot(toy_yaml(tmp_path))
    full = robot.full_model
    w = full.joints[full.getJointId("wheel")]
    pair = robot.q_full_locked[w.idx_q:w.idx_q + 2]
    np.testing.assert_allclose(pair, [math.cos(0.7), math.sin(0.7)])
    # the reduced model's tool frame is where the full model puts it at that angle
    q = robot.neutral()
    robot.update(q)
    qf = robot.q_full_locked.copy()
    for n in robot.joint_names:
        jr, jf = robot.joints[n], full.joints[full.getJointId(n)]
        qf[jf.idx_q:jf.idx_q + jf.nq] = q[jr.idx_q:jr.idx_q + jr.nq]
    data = full.createData()
    pin.framesForwardKinematics(full, data, qf)
    np.testing.assert_allclose(robot.frame_pose(robot.frame_id("tool_link")).homogeneous,
                               data.oMf[full.getFrameId("tool_link")].homogeneous, atol=1e-12)


@pytest.mark.parametrize("change, field, value, words", [
    ({"locked_pose": {"wheel": [1.0, 0.0, 0.0]}}, "locked_pose.wheel", [1.0, 0.0, 0.0], "needs 2"),
    ({"locked_pose": {"wheel": math.nan}}, "locked_pose.wheel", None, "finite"),
    ({"reference_posture": {"j1": 50.0}}, "reference_posture.j1", 50.0, "outside the joint"),
    ({"reference_posture": {"j2": math.inf}}, "reference_posture.j2", None, "finite"),
])
def test_bad_joint_values_name_file_field_and_value(tmp_path, change, field, value, words):
    path = toy_yaml(tmp_path, **change)
    with pytest.raises(ConfigError) as exc:
        load_robot(path)
    err = exc.value
    assert err.file == str(path) and err.field is not None and err.field.startswith(field)
    if value is not None:
        assert err.value == value
    assert words in str(err), str(err)


def test_baxter_locked_pose_outside_its_limits_and_non_finite(tmp_path):
    cfg = yaml.safe_load(robot_file("baxter.yaml").read_text())
    for bad, words in ((50.0, "outside the joint limits"), (math.nan, "finite"),
                       (math.inf, "finite")):
        cfg["locked_pose"]["left_s0"] = bad
        p = tmp_path / "r.yaml"
        p.write_text(yaml.safe_dump(cfg))
        with pytest.raises(ConfigError) as exc:
            load_robot(p)
        assert exc.value.field.startswith("locked_pose.left_s0") and words in str(exc.value)
        assert exc.value.file == str(p)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_capsule_ends_must_be_finite(tmp_path, bad):
    cfg = yaml.safe_load(robot_file("baxter.yaml").read_text())
    cfg["collision"]["right_wrist"][0]["b"] = [0.0, bad, 0.1]
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError) as exc:
        load_robot(p)
    assert exc.value.field == "collision.right_wrist[0].b[1]" and "finite" in str(exc.value)


def test_a_malformed_urdf_is_a_config_error(tmp_path):
    path = toy_yaml(tmp_path)
    (tmp_path / "toy.urdf").write_text("<robot name='x'><link name='a'/><joint name='j'>")
    with pytest.raises(ConfigError) as exc:
        load_robot(path)
    assert exc.value.field == "urdf" and "cannot be parsed" in str(exc.value)
    assert exc.value.file == str(path)


def test_duplicate_recovery_joints(tmp_path):
    path = toy_yaml(tmp_path, recovery_joints=["j1", "j4", "j1"])
    with pytest.raises(ConfigError, match=r"recovery_joints.*listed twice"):
        load_robot(path)


def test_named_frames_and_a_robot_without_an_ee_frame(tmp_path):
    robot = load_robot(toy_yaml(tmp_path, ee_frame=None, frames={"tip": "tool_link",
                                                                  "elbow": "l3"}))
    assert robot.ee_frame_id is None
    assert robot.frame_id("tip") == robot.model.getFrameId("tool_link")
    assert robot.frame_id("l3") == robot.frame_id("elbow")
    robot.update(robot.neutral())
    with pytest.raises(RuntimeError, match="names no ee_frame"):
        robot.ee_pose()


def test_an_unknown_frame_names_the_close_matches(baxter):
    with pytest.raises(ConfigError) as exc:
        baxter.frame_id("right_griper")
    assert exc.value.value == "right_griper" and "close matches: right_gripper" in str(exc.value)


def test_talos_loads_with_a_free_flyer():
    robot = load_robot(robot_file("talos.yaml"))
    assert robot.floating_joint == "root_joint" and robot.joint_names[0] == "root_joint"
    assert (robot.nq, robot.nv) == (39, 38)
    ff = robot.joints["root_joint"]
    assert (ff.nq, ff.nv, ff.kind) == (7, 6, "JointModelFreeFlyer")
    # the base's 6 velocities are variables with no limits; every other joint keeps its own
    assert np.all(np.isinf(robot.limits.v_max[:6])) and np.all(np.isinf(robot.limits.q_max[:6]))
    assert np.all(np.isfinite(robot.limits.v_max[6:])) and np.all(np.isfinite(
        robot.limits.q_max[6:]))
    q = robot.neutral()
    np.testing.assert_allclose(q[:7], [0, 0, 1.01927, 0, 0, 0, 1])
    robot.update(q)
    for foot in ("left_foot", "right_foot"):   # half-sitting: the soles on the floor
        assert abs(robot.frame_pose(robot.frame_id(foot)).translation[2]) < 1e-3
    # a base twist moves every frame rigidly
    q2 = robot.integrate(q, np.r_[0.1, 0.0, 0.0, 0.0, 0.0, 0.0, np.zeros(32)])
    robot.update(q2)
    assert abs(robot.frame_pose(robot.frame_id("left_foot")).translation[0] - 0.1 + 8.85e-3) \
        < 1e-3


@pytest.mark.parametrize("change, field", [
    ({"velocity_limits": {"root_joint": 1.0}}, "velocity_limits.root_joint"),
    ({"locked_pose": {"root_joint": [0, 0, 1, 0, 0, 0, 1]}}, "locked_pose.root_joint"),
])
def test_limits_on_a_floating_base_are_config_errors(tmp_path, change, field):
    cfg = yaml.safe_load(robot_file("talos.yaml").read_text())
    cfg.update(change)
    p = tmp_path / "talos.yaml"
    p.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError) as exc:
        load_robot(p)
    assert exc.value.field == field and exc.value.file == str(p)
    assert "floating base" in str(exc.value)


def test_both_baxter_arms_from_one_description():
    robot = load_robot(robot_file("baxter_both_arms.yaml"))
    assert robot.nv == 14 and robot.euclidean and robot.ee_frame_id is None
    assert [j[:4] for j in robot.joint_names].count("left") == 7
    robot.update(robot.neutral())
    left = robot.frame_pose(robot.frame_id("left_hand")).translation
    right = robot.frame_pose(robot.frame_id("right_hand")).translation
    np.testing.assert_allclose(left * [1, -1, 1], right, atol=1e-9)   # mirrored
    assert len(robot.capsules.link_names) == 16
