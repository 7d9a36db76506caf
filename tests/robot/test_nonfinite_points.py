"""Obstacle points with a NaN or inf coordinate (a depth camera's no-return
pixels) are dropped and counted, not an IndexError (issue 16); the native
``solve_points`` takes the same decision."""

from __future__ import annotations

import logging

import numpy as np

from tests.conftest import near_elbow
from wbc.perception.distance import closest_pairs as perception_pairs


def test_a_nan_point_among_good_ones_is_dropped(avoid_stack, caplog):
    q, _, obstacle = near_elbow(avoid_stack, [0.0, 0.12, 0.05])
    caps = avoid_stack.robot.capsules
    good = np.array([obstacle, obstacle + [0.3, 0.0, 0.0]])
    ref = caps.closest_pairs(good)
    assert caps.dropped_points == 0
    bad = np.vstack([[np.nan, 0.0, 0.0], good[:1], [0.0, np.inf, 1.0], good[1:]])
    with caplog.at_level(logging.DEBUG, logger="wbc.robot.capsules"):
        got = caps.closest_pairs(bad)
    assert caps.dropped_points == 2
    assert "dropped 2 of 4 obstacle points" in caplog.text
    assert [(p.link, p.distance) for p in got] == [(p.link, p.distance) for p in ref]
    assert caps.closest_pairs(np.full((3, 3), np.nan)) == []


def test_the_perception_stage_drops_them_too(avoid_stack):
    q, _, obstacle = near_elbow(avoid_stack, [0.0, 0.12, 0.05])
    caps = avoid_stack.robot.capsules
    A, B = caps.world_segments()
    args = (caps.links, caps.frame_ids, A, B, caps.radius)
    pts = np.array([[np.nan, 1.0, 1.0], obstacle, obstacle + [0.2, 0.0, 0.0]])
    for per, lab in (("link", None), ("capsule", None), ("link_cluster", np.array([0, 0, 1]))):
        got = perception_pairs(*args, pts, labels=lab, per=per)
        ref = perception_pairs(*args, pts[1:], labels=None if lab is None else lab[1:], per=per)
        assert got and [(p.link, p.distance) for p in got] == [(p.link, p.distance) for p in ref]


def test_the_native_tick_from_points_drops_them(avoid_stack):
    avoid_stack.use_engine("native")
    q, _, obstacle = near_elbow(avoid_stack, [0.0, 0.12, 0.05])
    pts = np.array([obstacle, [np.nan, 0.0, 0.0]])
    x = avoid_stack._native.solve_points(q, pts)
    assert avoid_stack._native._eng.dropped_points == 1
    assert np.isfinite(x).all()
    np.testing.assert_allclose(x, avoid_stack._native.solve_points(q, pts[:1]), atol=1e-12)
