"""Robot model: loading from YAML, kinematics against pinocchio and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yaml

from tests.conftest import ROOT, fd_jacobian, random_q
from wbc.errors import ConfigError
from wbc.robot import load_robot


def test_baxter_controls_the_seven_right_arm_joints(baxter):
    assert baxter.joint_names == ["right_s0", "right_s1", "right_e0", "right_e1", "right_w0",
                                  "right_w1", "right_w2"]
    assert baxter.nv == 7
    np.testing.assert_array_equal(baxter.recovery_indices, [1, 3, 5])
    # velocity limits come from the URDF: 1.5 rad/s shoulder/elbow, 4 rad/s wrist
    np.testing.assert_allclose(baxter.limits.v_max, [1.5, 1.5, 1.5, 1.5, 4.0, 4.0, 4.0])


def test_ee_pose_matches_the_full_urdf_model(baxter):
    """The reduced model's EE pose equals the full model's with the locked joints set."""
    full = baxter.full_model
    data = full.createData()
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = random_q(baxter, rng)
        qf = baxter.q_full_locked.copy()
        for i, name in enumerate(baxter.joint_names):
            qf[full.joints[full.getJointId(name)].idx_q] = q[i]
        pin.framesForwardKinematics(full, data, qf)
        baxter.update(q)
        ref = data.oMf[full.getFrameId("right_gripper")]
        np.testing.assert_allclose(baxter.ee_pose().homogeneous, ref.homogeneous, atol=1e-12)


def test_point_jacobian_matches_finite_differences(baxter):
    rng = np.random.default_rng(2)
    fid = baxter.frame_id("right_lower_elbow")
    local = np.array([0.03, -0.05, 0.08])
    for _ in range(5):
        q = random_q(baxter, rng)
        baxter.update(q)
        p = baxter.frame_pose(fid).act(local)
        J = baxter.point_jacobian(fid, p)
        J_fd = fd_jacobian(baxter, q, lambda: baxter.frame_pose(fid).act(local))
        np.testing.assert_allclose(J, J_fd, atol=1e-6)
        # the batched form agrees
        Jb = baxter.points_jacobian([fid, fid], np.array([p, p]))
        np.testing.assert_allclose(Jb[1], J, atol=1e-12)


def _panda_yaml(tmp_path):
    cfg = {
        "name": "panda",
        "urdf": {"package": "example-robot-data",
                 "path": "robots/panda_description/urdf/panda.urdf"},
        "controlled_joints": [f"panda_joint{i}" for i in range(1, 8)],
        "ee_frame": "panda_hand",
        "recovery_joints": ["panda_joint2", "panda_joint4", "panda_joint6"],
        "reference_posture": {"panda_joint2": -0.3, "panda_joint4": -2.0, "panda_joint6": 1.8,
                              "panda_joint1": 0.0, "panda_joint3": 0.0, "panda_joint5": 0.0,
                              "panda_joint7": 0.8},
        "collision": {
            "panda_link3": [{"a": [0, 0, -0.1], "b": [0, 0, 0.0], "radius": 0.07}],
            "panda_link4": [{"a": [0, 0, 0], "b": [-0.08, 0.1, 0], "radius": 0.07}],
            "panda_link5": [{"a": [0, 0, -0.25], "b": [0, 0, 0], "radius": 0.06}],
        },
    }
    path = tmp_path / "panda.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_a_second_robot_runs_the_same_stack(tmp_path):
    """Nothing about Baxter is hard-coded: a Panda from a YAML written here runs the
    paper's two-level stack and tracks a moved target."""
    from wbc.config.stack import StackConfig
    from wbc.stack import build_stack

    robot = load_robot(_panda_yaml(tmp_path))
    assert robot.nv == 7 and robot.config.ee_frame == "panda_hand"
    cfg = StackConfig.model_validate(yaml.safe_load((ROOT / "tasks" / "avoid.yaml").read_text())
                                     | {"robot": "unused"})
    cfg.levels[1].tasks[1].joints = None  # the robot's own recovery joints
    stack = build_stack(cfg, robot=robot)
    q = robot.neutral()
    robot.update(q)
    target = pin.SE3(robot.ee_pose())
    target.translation = target.translation + np.array([0.05, -0.03, 0.04])
    stack.pose.set_target(target)
    obstacle = robot.frame_pose(robot.frame_id("panda_link4")).translation + [0.0, 0.2, 0.0]
    for _ in range(300):
        robot.update(q)
        pairs = robot.capsules.closest_pairs(obstacle[None], max_distance=0.5)
        cmd = stack.step(q, pairs)
        assert cmd.ok, cmd.message
        q = cmd.q_target
    robot.update(q)
    assert np.linalg.norm(robot.ee_pose().translation - target.translation) < 1e-3


def _write(tmp_path, **changes):
    cfg = yaml.safe_load((ROOT / "robots" / "baxter.yaml").read_text())
    for k, v in changes.items():
        cfg[k] = v
    p = tmp_path / "robot.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


@pytest.mark.parametrize("change, field, value", [
    ({"controlled_joints": ["right_s0", "right_elbow"]}, "controlled_joints[1]", "right_elbow"),
    ({"ee_frame": "right_hand_tip"}, "ee_frame", "right_hand_tip"),
    ({"reference_posture": {"right_e1": 5.0}}, "reference_posture.right_e1", 5.0),
    ({"velocity_limits": {"right_s0": -1.0}}, "velocity_limits", None),
    ({"recovery_joints": ["right_s1", "left_e1"]}, "recovery_joints[1]", "left_e1"),
    ({"collision": {"right_forearm": []}}, "collision.right_forearm", "right_forearm"),
    ({"colision": {}}, "colision", None),
    ({"controlled_joints": "right_s0"}, "controlled_joints", "right_s0"),
])
def test_bad_robot_yaml_names_file_field_and_value(tmp_path, change, field, value):
    path = _write(tmp_path, **change)
    with pytest.raises(ConfigError) as exc:
        load_robot(path)
    err = exc.value
    assert err.file == str(path)
    assert err.field == field
    if value is not None:
        assert err.value == value
        assert repr(value) in str(err)
    assert str(path) in str(err) and field in str(err)


def test_urdf_from_a_file_relative_to_the_yaml(tmp_path, baxter):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(baxter.urdf_path.read_text())
    cfg = yaml.safe_load((ROOT / "robots" / "baxter.yaml").read_text())
    cfg["urdf"] = {"file": "arm.urdf"}
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(cfg))
    robot = load_robot(p)
    robot.update(robot.neutral())
    np.testing.assert_allclose(robot.ee_pose().translation, baxter.ee_pose().translation)
    cfg["urdf"] = {"file": "missing.urdf"}
    p.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="urdf.file"):
        load_robot(p)
