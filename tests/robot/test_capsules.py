"""The capsule collision model: covers the meshes; closest pairs are right."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import random_q
from wbc.robot.capsules import segment_point_distances
from wbc.robot.fit_capsules import link_vertices


def test_capsules_cover_the_link_meshes(baxter):
    """Every mesh vertex of a link with capsules lies inside one of its capsules."""
    verts = link_vertices(baxter)
    caps = baxter.capsules
    checked = 0
    for link in caps.link_names:
        V = verts[link]
        idx = [i for i, n in enumerate(caps.links) if n == link]
        d, _ = segment_point_distances(caps.a_local[idx], caps.b_local[idx], caps.radius[idx], V)
        # vertices of merged children (gripper fingers) are checked in the parent below
        assert np.min(d, axis=0).max() < 1e-3, link
        checked += len(V)
    assert checked > 1000


def _brute(A, B, r, P):
    out = np.empty((len(A), len(P)))
    for i in range(len(A)):
        for j in range(len(P)):
            best = np.inf
            for t in np.linspace(0, 1, 2001):
                best = min(best, np.linalg.norm(P[j] - (A[i] + t * (B[i] - A[i]))))
            out[i, j] = best - r[i]
    return out


def test_segment_point_distance_matches_dense_sampling():
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    r = np.array([0.1, 0.2, 0.05])
    P = rng.normal(size=(6, 3))
    d, _ = segment_point_distances(A, B, r, P)
    np.testing.assert_allclose(d, _brute(A, B, r, P), atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_closest_pair_is_the_minimum_over_points_and_capsules(seed):
    from tests.conftest import ROOT
    from wbc.robot import load_robot

    robot = _robot_cache.get("r") or _robot_cache.setdefault(
        "r", load_robot(ROOT / "robots" / "baxter.yaml"))
    rng = np.random.default_rng(seed)
    robot.update(random_q(robot, rng))
    P = robot.ee_pose().translation + rng.uniform(-0.8, 0.8, size=(500, 3))
    pairs = robot.capsules.closest_pairs(P, per="link")
    A, B = robot.capsules.world_segments()
    d, _ = segment_point_distances(A, B, robot.capsules.radius, P)
    for p in pairs:
        idx = [i for i, n in enumerate(robot.capsules.links) if n == p.link]
        assert np.isclose(p.distance, d[idx].min())
        # p_r on the surface, L = |p_r - p_obj| (outside), n points obstacle -> robot
        if p.distance > 0:
            assert np.isclose(np.linalg.norm(p.p_robot - p.p_obstacle), p.distance, atol=1e-9)
            np.testing.assert_allclose(p.normal, (p.p_robot - p.p_obstacle) / p.distance,
                                       atol=1e-9)
    assert [p.distance for p in pairs] == sorted(p.distance for p in pairs)
    assert {p.link for p in pairs} == set(robot.capsules.link_names)


_robot_cache: dict = {}


def test_thousands_of_points_vectorised(baxter):
    P = np.random.default_rng(0).uniform(-1, 1, size=(5000, 3))
    pairs = baxter.capsules.closest_pairs(P, max_distance=0.3)
    assert all(p.distance < 0.3 for p in pairs)
    assert baxter.capsules.closest_pairs(np.zeros((0, 3))) == []


def test_segment_segment_closest_points_match_a_dense_search():
    """The clamped closed form against a 401 x 401 grid over both segments,
    including parallel, crossing and point segments."""
    from wbc.robot.capsules import segment_segment_closest

    rng = np.random.default_rng(9)
    P0, P1 = rng.normal(0, 1, (40, 3)), rng.normal(0, 1, (40, 3))
    Q0, Q1 = rng.normal(0, 1, (40, 3)), rng.normal(0, 1, (40, 3))
    Q1[:5] = Q0[:5] + (P1[:5] - P0[:5]) * 0.7          # parallel
    P1[5:8] = P0[5:8]                                   # a point
    Q1[8:10] = Q0[8:10]
    p, q = segment_segment_closest(P0, P1, Q0, Q1)
    s = np.linspace(0, 1, 401)
    for k in range(40):
        a = P0[k] + s[:, None] * (P1[k] - P0[k])
        b = Q0[k] + s[:, None] * (Q1[k] - Q0[k])
        best = np.min(np.linalg.norm(a[:, None] - b[None], axis=2))
        d = np.linalg.norm(p[k] - q[k])
        assert d <= best + 1e-12 and d > best - 5e-3, (k, d, best)
        # the points lie on their segments
        for x, A, B in ((p[k], P0[k], P1[k]), (q[k], Q0[k], Q1[k])):
            t = np.dot(x - A, B - A) / max(np.dot(B - A, B - A), 1e-18)
            assert -1e-12 <= t <= 1 + 1e-12
            np.testing.assert_allclose(x, A + np.clip(t, 0, 1) * (B - A), atol=1e-9)
