"""Stage 6: closest pairs (wbc.perception.distance)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.perception.distance import closest_pairs
from wbc.perception.self_filter import CapsuleSet

from .conftest import random_q


def _cloud(robot, rng, n=400):
    robot.update(random_q(robot, rng))
    A, _ = robot.capsules.world_segments()
    return A.mean(0) + rng.normal(scale=0.4, size=(n, 3))


@pytest.mark.parametrize("per", ["link", "capsule"])
def test_pairs_equal_the_robot_capsule_model(robot, per):
    rng = np.random.default_rng(0)
    for _ in range(3):
        P = _cloud(robot, rng)
        ref = robot.capsules.closest_pairs(P, per=per, max_distance=0.3)
        A, B = robot.capsules.world_segments()
        cs = CapsuleSet.collision_model(robot)
        got = closest_pairs(cs.links, cs.frame_ids, A, B, cs.radius, P, per=per,
                            max_distance=0.3)
        assert [(p.link, p.frame_id) for p in got] == [(p.link, p.frame_id) for p in ref]
        for g, r in zip(got, ref, strict=True):
            assert g.distance == pytest.approx(r.distance, abs=1e-12)
            np.testing.assert_allclose(g.p_robot, r.p_robot, atol=1e-12)
            np.testing.assert_allclose(g.p_obstacle, r.p_obstacle, atol=1e-12)
            np.testing.assert_allclose(g.normal, r.normal, atol=1e-12)
            # (A19): n points from the obstacle to the robot, L = |p_r - p_obj|
            np.testing.assert_allclose(g.p_robot - g.p_obstacle, g.distance * g.normal,
                                       atol=1e-12)


def test_link_cluster_gives_a_pair_per_obstacle(robot):
    robot.update(robot.neutral())
    A, B = robot.capsules.world_segments()
    cs = CapsuleSet.collision_model(robot)
    k = cs.links.index("right_upper_forearm")
    mid = 0.5 * (A[k] + B[k])
    ax = (B[k] - A[k]) / np.linalg.norm(B[k] - A[k])
    n = np.cross(ax, [0, 0, 1.0])
    n /= np.linalg.norm(n)
    r = cs.radius[k]
    P = np.array([mid + n * (r + 0.10), mid - n * (r + 0.15)])
    lab = np.array([0, 1])
    link = closest_pairs(cs.links, cs.frame_ids, A, B, cs.radius, P, lab, per="link",
                         max_distance=0.2)
    both = closest_pairs(cs.links, cs.frame_ids, A, B, cs.radius, P, lab, per="link_cluster",
                         max_distance=0.2)
    fa = [p for p in link if p.link == "right_upper_forearm"]
    fb = [p for p in both if p.link == "right_upper_forearm"]
    assert len(fa) == 1 and fa[0].distance == pytest.approx(0.10, abs=1e-9)
    assert sorted(round(p.distance, 6) for p in fb) == [0.1, 0.15]
    # normals point away from each obstacle
    assert {tuple(np.round(p.normal, 6)) for p in fb} == {tuple(np.round(-n, 6)),
                                                          tuple(np.round(n, 6))}
    assert all(p.distance < 0.2 for p in both)
    assert [p.distance for p in both] == sorted(p.distance for p in both)
