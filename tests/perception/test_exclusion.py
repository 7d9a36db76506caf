"""Stage 4: EE-attached exclusion regions (wbc.perception.exclusion)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc.perception.config import RegionConfig
from wbc.perception.exclusion import ExclusionRegions

from .conftest import random_q


def test_region_moves_with_the_ee_frame(robot):
    reg = ExclusionRegions(robot, [RegionConfig(frame="ee", center=(0, 0, 0.1),
                                                half_extents=(0.05, 0.05, 0.1))], margin=0.01)
    data = robot.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(4):
        q = random_q(robot, rng)
        pin.framesForwardKinematics(robot.model, data, q)
        M = data.oMf[robot.ee_frame_id]
        local = np.array([[0, 0, 0.1], [0.059, 0, 0.1], [0.061, 0, 0.1], [0, 0, 0.209],
                          [0, 0, 0.211], [0, 0, -0.009], [0, 0, -0.011]])
        P = local @ M.rotation.T + M.translation
        assert reg.mask(P, data).tolist() == [True, True, False, True, False, True, False]


def test_rotated_region_and_world_region(robot):
    R = RegionConfig(frame="world", center=(1.0, 0.0, 0.0), rpy=(0.0, 0.0, np.pi / 4),
                     half_extents=(0.2, 0.01, 0.1))
    reg = ExclusionRegions(robot, [R])
    d = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0])
    P = np.array([[1.0, 0, 0] + 0.15 * d, [1.0, 0, 0] + 0.15 * np.array([1.0, 0, 0])])
    assert reg.mask(P, None).tolist() == [True, False]
