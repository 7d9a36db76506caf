"""The Cartesian orientation DMP on unit quaternions, on its own."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.learning import orientation as so3
from wbc.learning.orientation_dmp import OrientationDMP

T = 2.0


def _angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    return 2 * np.arccos(np.clip(np.abs(np.sum(q1 * q2, axis=-1)), 0.0, 1.0))


def test_fit_reproduces_a_quaternion_path_on_so3(refs) -> None:
    t = np.linspace(0.0, T, 801)
    q = refs.orientation_truth(t / T)
    q[::2] *= -1.0  # the sign of a quaternion is arbitrary: signs are made continuous
    odmp = OrientationDMP().fit(t, q)
    traj = odmp.rollout(t[1] - t[0])
    np.testing.assert_allclose(np.linalg.norm(traj.quaternion, axis=1), 1.0, atol=1e-14)
    assert _angle(traj.quaternion, q).max() < np.radians(0.05)
    # the angular velocity is the derivative of the rotation (world frame)
    rot = so3.to_matrix(traj.quaternion)
    skew = np.einsum("nij,nkj->nik", np.gradient(rot, traj.t, axis=0), rot)
    w_num = np.column_stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]])
    np.testing.assert_allclose(traj.angular_velocity[2:-2], w_num[2:-2], atol=1e-3)
    # one tick at a time gives the rollout
    odmp.reset()
    steps = [odmp.step(t[1] - t[0]) for _ in range(100)]
    np.testing.assert_allclose([s[0] for s in steps], traj.quaternion[1:101], atol=1e-9)
    np.testing.assert_allclose([s[1] for s in steps], traj.angular_velocity[1:101], atol=1e-8)


def test_new_start_and_goal_orientations(refs) -> None:
    t = np.linspace(0.0, T, 801)
    odmp = OrientationDMP().fit(t, refs.orientation_truth(t / T))
    q_start = so3.multiply(odmp.start, so3.exp([0.2, 0.0, 0.0]))
    q_goal = so3.multiply(odmp.goal, so3.exp([0.0, 0.0, 0.4]))
    odmp.configure(start=q_start, goal=q_goal, tau=1.5 * T)
    traj = odmp.rollout(0.01, t_end=1.5 * odmp.tau)
    assert _angle(traj.quaternion[0], q_start) < 1e-12
    assert _angle(traj.quaternion[-1], q_goal) < 1e-3
    back = OrientationDMP.from_dict(odmp.to_dict())
    np.testing.assert_allclose(back.rollout(0.01).quaternion, odmp.rollout(0.01).quaternion,
                               atol=1e-14)


def test_orientation_dmp_refuses_what_its_chart_cannot_hold() -> None:
    t = np.linspace(0.0, T, 201)
    q = so3.exp(np.outer(t / T * 3.0, [0.0, 0.0, 1.0]))  # 172 degrees about z
    with pytest.raises(ValueError, match="deg from the start"):
        OrientationDMP().fit(t, q)
    with pytest.raises(ValueError, match="quaternions"):
        OrientationDMP().fit(t, np.zeros((201, 3)))
