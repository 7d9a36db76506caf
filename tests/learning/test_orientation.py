"""Orientation on SO(3): log map about the start, rates, and the Move stage's orientation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from wbc.learning import DMP, OrientationChart
from wbc.learning import orientation as so3


def test_exp_log_match_scipy_and_invert() -> None:
    rng = np.random.default_rng(0)
    r = rng.normal(size=(200, 3)) * rng.choice([1e-9, 1e-3, 0.05, 0.5, 1.5], size=(200, 1))
    r /= np.maximum(1.0, np.linalg.norm(r, axis=1, keepdims=True) / 3.0)  # angles below pi
    q = so3.exp(r)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(so3.log(q), r, atol=1e-12)
    ref = Rotation.from_rotvec(r).as_quat()  # scipy: scalar last
    np.testing.assert_allclose(q, ref, atol=1e-12)
    np.testing.assert_allclose(so3.to_matrix(q), Rotation.from_quat(q).as_matrix(), atol=1e-12)
    p = so3.normalize(rng.normal(size=(200, 4)))
    ref_mul = (Rotation.from_quat(p) * Rotation.from_quat(q)).as_quat()
    got = so3.multiply(p, q)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", got, ref_mul)), 1.0, atol=1e-12)
    for i in range(5):
        np.testing.assert_allclose(so3.exp_scalar(r[i].tolist()), q[i], atol=1e-15)
        np.testing.assert_allclose(so3.multiply_scalar(tuple(p[i]), tuple(q[i])), got[i],
                                   atol=1e-15)


def test_chart_always_gives_unit_quaternions() -> None:
    ch = OrientationChart(so3.normalize([0.3, -0.2, 0.5, 0.7]))
    r = np.random.default_rng(1).normal(size=(500, 3)) * 3.0  # far beyond pi too
    q = ch.from_chart(r)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.all(q[:, 3] >= 0.0)
    small = r / np.linalg.norm(r, axis=1, keepdims=True) * 2.5
    np.testing.assert_allclose(ch.to_chart(ch.from_chart(small)), small, atol=1e-12)


def test_world_rates_match_finite_differences() -> None:
    t = np.linspace(0.0, 1.0, 20001)
    h = t[1] - t[0]
    for scale in (1.0, 1e-3):  # large rotations and the small-angle series
        r = scale * np.column_stack([0.3 * np.sin(2 * t) + 0.01, 1.2 * t**2, -0.5 * np.cos(3 * t)])
        rd = np.gradient(r, h, axis=0)
        rdd = np.gradient(rd, h, axis=0)
        ch = OrientationChart(so3.normalize([0.1, 0.2, 0.3, 0.9]))
        q, w, wd = ch.world_rates(r, rd, rdd)
        rot = so3.to_matrix(q)
        skew = np.einsum("nij,nkj->nik", np.gradient(rot, h, axis=0), rot)  # dR/dt R^T = [w]x
        w_num = np.column_stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]])
        inner = slice(10, -10)
        np.testing.assert_allclose(w[inner], w_num[inner], atol=1e-7 * scale + 1e-12)
        wd_num = np.gradient(w, h, axis=0)
        np.testing.assert_allclose(wd[inner], wd_num[inner], atol=1e-6 * scale + 1e-12)
        i = 7000
        qs, ws, wds = ch.world_rates_scalar(r[i].tolist(), rd[i].tolist(), rdd[i].tolist())
        np.testing.assert_allclose(qs, q[i], atol=1e-15)
        np.testing.assert_allclose(ws, w[i], atol=1e-14)
        np.testing.assert_allclose(wds, wd[i], atol=1e-13)


def test_right_jacobian_maps_chart_rates_to_body_rates() -> None:
    r = np.array([0.4, -0.3, 0.9])
    rd = np.array([0.2, 0.5, -0.1])
    h = 1e-6
    q0 = so3.exp(r - h * rd)
    q1 = so3.exp(r + h * rd)
    dq = so3.multiply(so3.conjugate(so3.exp(r)), q1)
    dq_back = so3.multiply(so3.conjugate(so3.exp(r)), q0)
    w_num = (so3.log(dq) - so3.log(dq_back)) / (2 * h)
    np.testing.assert_allclose(so3.right_jacobian(r) @ rd, w_num, atol=1e-8)


def test_quaternion_mean_and_continuity() -> None:
    base = so3.normalize([0.1, 0.7, 0.1, 0.7])
    rng = np.random.default_rng(2)
    qs = so3.multiply(base, so3.exp(rng.normal(size=(400, 3)) * 0.05))
    qs[::2] *= -1.0  # sign flips: same orientations
    m = so3.mean(qs)
    assert abs(m @ base) == pytest.approx(1.0, abs=1e-3)
    cont = so3.make_continuous(qs)
    assert np.all(np.einsum("ij,ij->i", cont[1:], cont[:-1]) > 0.0)


def test_orientation_dmp_in_the_chart_reproduces_and_generalises() -> None:
    t = np.linspace(0.0, 3.0, 601)
    u = t / 3.0
    m = 10 * u**3 - 15 * u**4 + 6 * u**5
    q_start = so3.normalize([0.0, 1.0, 0.0, 0.1])
    r_path = np.column_stack([0.3 * m, 0.15 * np.sin(np.pi * m), 0.9 * m])
    q_path = so3.multiply(q_start, so3.exp(r_path))
    ch = OrientationChart(q_path[0])
    dmp = DMP(3).fit(t, ch.to_chart(q_path))
    roll = dmp.rollout(t[1] - t[0])
    q_roll = ch.from_chart(roll.y)
    angle = 2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", q_roll, q_path)), 0, 1))
    assert angle.max() < 1e-3  # rad
    # a new goal orientation, 20 deg further about the EE z axis
    q_goal = so3.multiply(q_path[-1], so3.exp([0.0, 0.0, np.radians(20.0)]))
    dmp.configure(goal=ch.to_chart(q_goal))
    end = ch.from_chart(dmp.rollout(0.01, t_end=4.5).y[-1])
    assert 2 * np.arccos(min(1.0, abs(float(end @ q_goal)))) < 1e-3


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
       st.floats(0.0, 3.1), st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))
def test_chart_round_trip_property(axis: list[float], angle: float, origin: list[float]) -> None:
    a = np.asarray(axis)
    if np.linalg.norm(a) < 1e-3 or np.linalg.norm(origin) < 1e-3:
        return
    r = a / np.linalg.norm(a) * angle
    ch = OrientationChart(np.asarray(origin))
    q = ch.from_chart(r)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-14
    np.testing.assert_allclose(ch.to_chart(q), r, atol=1e-9)
