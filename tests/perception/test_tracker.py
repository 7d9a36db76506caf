"""Temporal handling (wbc.perception.tracker): latest frame, stale frames, dropouts."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.perception import synthetic as syn
from wbc.perception.tracker import FrameStatus, JointHistory, ObstacleTracker

from .conftest import elbow_ball, scene_frame


def _ball(perception, q):
    sf = perception.self_filter
    sf.update(q)
    k = sf.arm.links.index("right_upper_forearm")
    return syn.Sphere(sf.A[k] + np.array([0.0, -0.30, 0.0]), 0.05)


def test_joint_history_interpolates_and_forgets():
    h = JointHistory(span=0.5)
    for i in range(11):
        h.record(0.1 * i, np.full(2, float(i)))
    np.testing.assert_allclose(h.at(0.75), [7.5, 7.5])
    np.testing.assert_allclose(h.at(5.0), [10.0, 10.0])        # clamped at the newest
    assert len(h) <= 8                                          # about span / dt samples kept
    with pytest.raises(ValueError):
        h.record(0.5, np.zeros(2))


def test_policy_fresh_stale_stop_and_no_frame(perception, q_grasp):
    tr = ObstacleTracker(perception)
    tm = tr.timing
    assert tr.policy(np.inf)[:2] == (FrameStatus.NO_FRAME, 0.0)
    assert tr.policy(0.0)[:2] == (FrameStatus.FRESH, 1.0)
    mid = 0.5 * (tm.fresh_timeout + tm.stop_timeout)
    st, scale, margin = tr.policy(mid)
    assert st == FrameStatus.STALE and scale == pytest.approx(0.5)
    assert margin == pytest.approx(tm.obstacle_speed * (mid - tm.fresh_timeout))
    assert tr.policy(tm.stop_timeout)[:2] == (FrameStatus.STOP, 0.0)


def test_controller_ticks_between_frames_and_a_dropout_slows_then_stops(perception, q_grasp):
    ball = _ball(perception, q_grasp)
    tr = ObstacleTracker(perception)
    assert tr.tick(0.0, q_grasp, None).must_stop               # no frame yet: do not move
    frame = scene_frame(perception, q_grasp, [ball], t=0.0, seq=0)
    s0 = tr.tick(0.01, q_grasp, frame)
    assert s0.new_frame and s0.status == FrameStatus.FRESH and s0.speed_scale == 1.0
    L0 = s0.min_distance
    assert 0.05 < L0 < 0.4
    # the controller runs at 100 Hz; the same frame is not processed again
    s1 = tr.tick(0.02, q_grasp, frame)
    assert not s1.new_frame and tr.frames == 1 and s1.min_distance == pytest.approx(L0)
    # camera dropout: the frame ages; the obstacle is kept and comes closer, speed falls
    prev_scale, prev_L = 1.0, L0
    for t in np.arange(0.15, 0.5, 0.05):
        s = tr.tick(float(t), q_grasp, frame)
        assert s.status == FrameStatus.STALE and s.pairs, "never ignore the obstacle"
        assert s.speed_scale < prev_scale and s.min_distance < prev_L
        assert s.min_distance == pytest.approx(L0 - tr.timing.obstacle_speed
                                               * (s.age - tr.timing.fresh_timeout))
        prev_scale, prev_L = s.speed_scale, s.min_distance
    s = tr.tick(0.6, q_grasp, frame)
    assert s.status == FrameStatus.STOP and s.must_stop and s.pairs
    # the camera comes back: fresh again
    s = tr.tick(0.62, q_grasp, scene_frame(perception, q_grasp, [ball], t=0.61, seq=1))
    assert s.new_frame and s.status == FrameStatus.FRESH and s.speed_scale == 1.0
    assert s.min_distance == pytest.approx(L0, abs=0.01)


def test_pairs_follow_the_robot_between_frames(robot, perception, q_grasp):
    from wbc.robot.capsules import segment_point_distances

    c, rad = elbow_ball(perception, q_grasp, 0.10)
    ball = syn.Sphere(c, rad)
    tr = ObstacleTracker(perception)
    frame = scene_frame(perception, q_grasp, [ball], t=0.0)

    def truth(q):
        sf = perception.self_filter
        sf.update(q)
        d, _ = segment_point_distances(sf.A, sf.B, sf.arm.radius, np.array([ball.center]))
        return float(d.min()) - ball.radius

    L0 = tr.tick(0.0, q_grasp, frame).min_distance
    q = q_grasp.copy()
    q[robot.joint_index["right_s1"]] -= 0.25                    # the arm lifts
    L1 = tr.tick(0.02, q, frame).min_distance
    assert abs(truth(q) - truth(q_grasp)) > 0.015
    assert abs(L1 - truth(q)) < 0.015 and abs(L0 - truth(q_grasp)) < 0.015


def test_frame_is_filtered_with_the_configuration_at_its_exposure_time(robot, perception,
                                                                      q_grasp):
    """The robot moved since the exposure: using q now would see the arm as an obstacle."""
    tr = ObstacleTracker(perception)
    q_then = q_grasp
    q_now = q_grasp.copy()
    q_now[robot.joint_index["right_s0"]] += 0.3
    tr.tick(0.00, q_then)
    tr.tick(0.03, q_now)
    frame = scene_frame(perception, q_then, [], t=0.0, seq=5)   # exposed at t = 0
    s = tr.tick(0.04, q_now, frame)
    assert s.new_frame and s.result.clusters == []
    np.testing.assert_allclose(s.result.q, q_then)
    assert perception.update(frame, q_now).clusters != []


def test_out_of_order_frame_is_ignored(perception, q_grasp):
    tr = ObstacleTracker(perception)
    tr.tick(0.0, q_grasp, scene_frame(perception, q_grasp, [], t=0.0, seq=1))
    s = tr.tick(0.1, q_grasp, scene_frame(perception, q_grasp, [], t=-0.1, seq=0))
    assert not s.new_frame and tr.ignored == 1 and s.result.seq == 1
