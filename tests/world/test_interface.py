"""The controller's only view of the world: wbc.interface.RobotInterface."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.interface import (
    CameraIntrinsics,
    Clock,
    DepthFrame,
    RobotInterface,
    WrenchSample,
    depth_to_points,
)

PROTOCOL = {"joint_names", "ft_frame", "clock", "joint_state", "wrench", "depth_frame",
            "command"}


def test_the_simulated_robot_implements_the_protocol_and_nothing_more(make_world):
    world = make_world()
    robot = world.robot
    assert isinstance(robot, RobotInterface)
    assert isinstance(robot.clock, Clock)
    public = {n for n in dir(robot) if not n.startswith("_")}
    assert public == PROTOCOL                       # no ground truth through here
    js = robot.joint_state()
    assert js.names == robot.joint_names and js.q.shape == js.dq.shape == (7,)
    assert js.t == robot.clock.now() == 0.0
    assert robot.depth_frame() is None               # this world has no camera
    robot.clock.sleep_until(0.1)
    assert robot.clock.now() == pytest.approx(0.1)
    assert isinstance(robot.wrench(), WrenchSample)


def test_encoder_noise_is_on_the_measurement_only(make_world):
    world = make_world(robot={"position_noise": 1e-3, "velocity_noise": 1e-2})
    q = np.array([world.robot.joint_state().q for _ in range(200)])
    truth = world.truth.joint_positions()
    assert np.std(q - truth) == pytest.approx(1e-3, rel=0.15)
    assert np.abs(np.mean(q - truth)) < 3e-4


def test_squeeze_is_minus_fz():
    w = WrenchSample(t=0.0, seq=0, force=np.array([0.1, 0.2, -12.5]), torque=np.zeros(3),
                     frame="ee")
    assert w.squeeze == 12.5


def test_depth_to_points_back_projects_through_the_pose():
    K = CameraIntrinsics(4, 3, 2.0, 2.0, 1.5, 1.0, 0.1, 10.0)
    depth = np.full((3, 4), np.nan, dtype=np.float32)
    depth[1, 1] = 2.0                       # u = 1, v = 1
    depth[0, 3] = 1.0                       # u = 3, v = 0
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, 3.0]
    f = DepthFrame(t=0.0, seq=0, depth=depth, intrinsics=K, pose=T)
    pc = f.points_camera()
    assert np.allclose(sorted(map(tuple, pc)), sorted([(-0.5, 0.0, 2.0), (0.75, -0.5, 1.0)]))
    assert np.allclose(np.sort(f.points_world(), axis=0), np.sort(pc + [1, 2, 3], axis=0))
    assert np.allclose(K.K, [[2, 0, 1.5], [0, 2, 1.0], [0, 0, 1]])
    assert len(depth_to_points(depth, K, T, stride=2)) == 0 + 0  # (1,1),(0,3) are odd
