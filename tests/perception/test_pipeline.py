"""The whole pipeline on synthetic frames of known scenes (wbc.perception.pipeline).

The robot is drawn from its own capsules (5 mm thinner), the camera is the one
of scenarios/default.yaml; exact geometry gives exact ground truth.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.perception import synthetic as syn
from wbc.perception.pipeline import STAGES
from wbc.perception.shape import shape_distances
from wbc.robot.capsules import segment_point_distances

from .conftest import elbow_ball as _elbow_ball
from .conftest import random_q, scene_frame


def _true_distance(perception, c, radius):
    sf = perception.self_filter
    d, _ = segment_point_distances(sf.A, sf.B, sf.arm.radius, c[None])
    return float(d.min()) - radius


def test_sphere_near_the_elbow_is_found_within_15_mm(perception, q_grasp):
    for gap in (0.08, 0.15):
        c, rad = _elbow_ball(perception, q_grasp, gap)
        f = scene_frame(perception, q_grasp, [syn.Sphere(c, rad)])
        res = perception.update(f, q_grasp)
        assert len(res.clusters) == 1
        assert np.linalg.norm(res.clusters[0].centroid - c) < rad + 0.01
        truth = _true_distance(perception, c, rad)
        assert truth == pytest.approx(gap, abs=1e-6)
        assert abs(res.min_distance - truth) < 0.015
        near = res.pairs[0]
        assert near.link in ("right_upper_forearm", "right_lower_elbow", "right_upper_elbow")
        # p_obj is on the ball's surface, the normal points from it to the robot
        assert abs(np.linalg.norm(near.p_obstacle - c) - rad) < 0.012
        assert near.normal @ (near.p_robot - c) > 0


def test_robot_alone_gives_no_obstacle_at_random_poses(robot, perception):
    rng = np.random.default_rng(11)
    for i in range(6):
        q = random_q(robot, rng)
        f = scene_frame(perception, q, [], rng=np.random.default_rng(i))
        res = perception.update(f, q)
        assert res.counts["voxel"] > 200, "the robot must be in view"
        assert res.clusters == [] and res.pairs == []


def test_the_filter_needs_the_right_configuration(robot, perception):
    """The same frame with a wrong joint state shows the arm as an obstacle."""
    rng = np.random.default_rng(12)
    q = random_q(robot, rng)
    f = scene_frame(perception, q, [])
    q_wrong = q.copy()
    q_wrong[robot.joint_index["right_s0"]] += 0.4
    assert perception.update(f, q_wrong).pairs != []
    assert perception.update(f, q).pairs == []


def test_two_obstacles_give_two_clusters(perception, q_grasp):
    c1, r1 = _elbow_ball(perception, q_grasp, 0.10)
    sf = perception.self_filter
    k = sf.arm.links.index("right_upper_shoulder")
    c2 = sf.A[k] + np.array([0.25, -0.35, 0.05])
    f = scene_frame(perception, q_grasp, [syn.Sphere(c1, r1), syn.Sphere(c2, 0.05)])
    res = perception.update(f, q_grasp)
    assert len(res.clusters) == 2
    cents = sorted([c.centroid for c in res.clusters], key=lambda x: np.linalg.norm(x - c1))
    assert np.linalg.norm(cents[0] - c1) < 0.06 and np.linalg.norm(cents[1] - c2) < 0.06


def test_noise_and_missing_pixels_give_no_phantom_obstacle(robot, perception, q_grasp):
    rng = np.random.default_rng(13)
    for i in range(3):
        q = q_grasp if i == 0 else random_q(robot, rng)
        f = scene_frame(perception, q, [], rng=np.random.default_rng(100 + i), sigma=0.004,
                        dropout=0.2, speckle=0.003)
        res = perception.update(f, q)
        assert res.counts["voxel"] > 100
        assert res.clusters == [], [(c.support, len(c.points)) for c in res.clusters]


def test_carried_box_and_partner_hands_give_no_obstacle(robot, perception, q_grasp):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q_grasp)
    M = data.oMf[robot.ee_frame_id]

    def ee_box(c, half):
        return syn.Box(M.rotation @ np.array(c) + M.translation, half, M.rotation)

    box = ee_box([0, 0, 0.11], [0.15, 0.10, 0.10])              # EE x across, y down, z squeeze
    pad = ee_box([0, 0, 0.005], [0.05, 0.05, 0.005])
    palms = [ee_box([s * 0.09, 0, 0.222], [0.045, 0.06, 0.012]) for s in (-1, 1)]
    f = scene_frame(perception, q_grasp, [box, pad, *palms])
    res = perception.update(f, q_grasp)
    assert res.counts["self_filter"] > 50, "box and hands must be in view"
    assert res.clusters == []
    # without the exclusion regions they would be obstacles (the test sees them)
    from wbc.perception.pipeline import Perception

    cfg = perception.config.model_copy(deep=True)
    cfg.exclusion.regions = []
    assert Perception(robot, cfg).update(f, q_grasp).clusters != []


def test_timings_counts_and_pairs_at_a_new_configuration(robot, perception, q_grasp):
    c, rad = _elbow_ball(perception, q_grasp, 0.12)
    f = scene_frame(perception, q_grasp, [syn.Sphere(c, rad)])
    res = perception.update(f, q_grasp)
    assert set(res.timings) == {*STAGES, "total"}
    assert res.timings["total"] >= sum(res.timings[s] for s in STAGES) - 1e-6
    assert res.counts["cloud"] >= res.counts["voxel"] >= res.counts["self_filter"]
    # the same obstacle points against the robot at another q
    q2 = q_grasp.copy()
    q2[robot.joint_index["right_e1"]] -= 0.3
    pairs = perception.pairs_at(q2, res)
    sf = perception.self_filter
    sf.update(q2)
    d, _ = segment_point_distances(sf.A, sf.B, sf.arm.radius, res.points)
    # the visible points and the solid fitted behind them (the ball's hidden side)
    assert [s.kind for s in res.shapes] == ["sphere"]
    dS, _, _ = shape_distances(sf.A, sf.B, sf.arm.radius, res.shapes)
    assert pairs[0].distance == pytest.approx(min(d.min(), dS.min()), abs=1e-12)
    assert pairs[0].distance <= d.min()
    assert perception.pairs_at(q_grasp, res)[0].distance == pytest.approx(res.min_distance)


def test_points_beyond_the_region_of_interest_are_not_examined(perception, q_grasp):
    far = syn.Sphere([0.3, -2.5, 0.3], 0.2)          # 2 m from the arm, in view
    f = scene_frame(perception, q_grasp, [far], with_robot=False)
    res = perception.update(f, q_grasp)
    assert res.counts["cloud"] == 0 and res.clusters == []
