"""Stage 3: the self filter (wbc.perception.self_filter)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.perception.self_filter import SelfFilter, StaticLattice, capsule_distances
from wbc.robot.capsules import segment_point_distances

from .conftest import random_q, robot_shapes


def test_capsule_distances_match_the_robot_module():
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    B[0] = A[0]                                           # a degenerate capsule (a sphere)
    r = rng.uniform(0.01, 0.2, 7)
    P = rng.normal(size=(300, 3))
    d1, t1 = segment_point_distances(A, B, r, P)
    d2, t2 = capsule_distances(A, B, r, P)
    np.testing.assert_allclose(d2, d1, atol=1e-12)
    np.testing.assert_allclose(t2, t1, atol=1e-12)


def test_margin_is_the_boundary(robot, config):
    sf = SelfFilter(robot, {}, margin=0.03)
    q = robot.neutral()
    sf.update(q)
    A, B, r = sf.A[2], sf.B[2], sf.arm.radius[2]
    mid = 0.5 * (A + B)
    axis = (B - A) / np.linalg.norm(B - A)
    n = np.cross(axis, [0.0, 0.0, 1.0])
    n /= np.linalg.norm(n)
    # capsules of other links may be nearer: probe on the side facing away from them
    pts = np.array([mid + n * (r + 0.029), mid + n * (r + 0.031)])
    d, _ = capsule_distances(sf.A, sf.B, sf.arm.radius, pts)
    assert d.min(axis=0)[0] == pytest.approx(0.029, abs=1e-9)
    res = sf.apply(pts)
    assert res.robot.tolist() == [True, False]


def test_static_lattice_is_exact(robot, config):
    sf = SelfFilter(robot, config.self_filter.body, margin=0.03)
    i = np.flatnonzero(sf.body.static)
    A, B, r = sf._sA[i], sf._sB[i], sf.body.radius[i]
    lat = StaticLattice(A, B, r, 0.03, 0.02)
    rng = np.random.default_rng(3)
    lo, hi = A.min(0) - 0.4, A.max(0) + 0.4
    P = rng.uniform(lo, hi, (20000, 3))
    d, _ = capsule_distances(A, B, r, P)
    np.testing.assert_array_equal(lat.within(P), d.min(axis=0) < 0.03)
    # and it is a real saving: most points are decided without the exact test
    assert np.mean(lat.classify(P) == StaticLattice.BOUNDARY) < 0.3


def test_the_controllers_model_is_not_disturbed(robot, config):
    q0 = robot.neutral()
    robot.update(q0)
    ee_before = robot.ee_pose().translation.copy()
    sf = SelfFilter(robot, config.self_filter.body)
    sf.update(q0 + 0.5)
    sf.apply(np.zeros((5, 3)))
    np.testing.assert_array_equal(robot.ee_pose().translation, ee_before)


def test_robot_surface_is_removed_at_random_poses(robot, perception):
    """Points sampled on the whole robot (arm and body) at random poses are the robot."""
    rng = np.random.default_rng(4)
    sf = perception.self_filter
    for _ in range(5):
        q = random_q(robot, rng)
        shapes = robot_shapes(perception, q, shrink=0.0)
        pts = []
        for c in shapes:                      # points on each capsule surface
            a, b = np.asarray(c.a), np.asarray(c.b)
            t = rng.uniform(0, 1, (40, 1))
            v = rng.normal(size=(40, 3))
            v /= np.linalg.norm(v, axis=1, keepdims=True)
            pts.append(a + t * (b - a) + (c.radius + rng.uniform(-0.01, 0.025, (40, 1))) * v)
        P = np.vstack(pts)
        sf.update(q)
        assert sf.apply(P).robot.all()
        # ... and the same points are not the robot at another pose (the filter uses q)
        sf.update(random_q(robot, rng))
        assert not sf.apply(P).robot.all()
