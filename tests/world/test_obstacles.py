"""Obstacles on scripted paths and the ground-truth robot-obstacle distances."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.profiles import min_jerk
from wbc.world.obstacles import ObstaclePath
from wbc.world.scenario import ObstacleConfig


def path_cfg() -> ObstacleConfig:
    return ObstacleConfig(name="o", shape="sphere", size=[0.05], path=[
        {"t": 1.0, "pos": [1.0, 0.0, 0.0]}, {"t": 3.0, "pos": [0.0, 0.0, 0.0]},
        {"t": 4.0, "pos": [0.0, 0.0, 0.0]}, {"t": 5.0, "pos": [0.0, 1.0, 0.0],
                                            "rpy": [0.0, 0.0, 1.0]}])


def test_path_is_minimum_jerk_between_waypoints_and_holds_outside():
    p = ObstaclePath(path_cfg())
    assert np.allclose(p.at(0.0)[0], [1, 0, 0]) and np.allclose(p.at(1.0)[0], [1, 0, 0])
    assert np.allclose(p.at(2.0)[0], [0.5, 0, 0])                  # min-jerk midpoint
    assert np.allclose(p.at(1.5)[0], [1 - min_jerk(0.25), 0, 0])
    assert np.allclose(p.at(3.5)[0], [0, 0, 0])
    assert np.allclose(p.at(9.0)[0], [0, 1, 0])
    q = p.at(9.0)[1]
    assert np.allclose(q, [np.cos(0.5), 0, 0, np.sin(0.5)])
    assert p.moving(2.0) and not p.moving(3.5) and not p.moving(0.5)


def test_default_obstacle_approaches_the_elbow_at_4_s_and_leaves(make_world, default_dict):
    world = make_world(obstacles=default_dict["obstacles"])
    d = {}
    for t in (1.0, 4.0, 4.5, 7.0):
        world.robot.clock.sleep_until(t)
        d[t] = world.truth.closest_pairs(max_distance=1.5)
    near = d[4.0][0]
    assert near.link in ("right_upper_elbow", "right_lower_elbow", "right_upper_forearm")
    assert 0.0 < near.distance < 0.10
    assert d[1.0] == [] or d[1.0][0].distance > 0.4
    assert d[7.0] == [] or d[7.0][0].distance > 0.4
    pos = world.truth.obstacle_poses()["forearm"][0]
    assert np.allclose(pos, default_dict["obstacles"][0]["path"][-1]["pos"])


def test_ground_truth_distance_is_the_controllers_capsule_distance(make_world):
    world = make_world()
    rm = world.robot_model
    rm.update(world.truth.joint_positions())
    A, B = rm.capsules.world_segments()
    i = rm.capsules.links.index("right_upper_forearm")
    c = 0.5 * (A[i] + B[i]) + np.array([0.0, -0.25, 0.1])
    obs = [{"name": "ball", "shape": "sphere", "size": [0.06],
            "path": [{"t": 0, "pos": c.tolist()}]}]
    world = make_world(obstacles=obs)
    pairs = world.truth.closest_pairs(max_distance=1.0)
    mine = {p.link: p for p in rm.capsules.closest_pairs(c[None, :])}
    for p in pairs:
        ref = mine[p.link]
        assert p.distance == pytest.approx(ref.distance - 0.06, abs=1e-6)
        assert np.allclose(p.p_robot, ref.p_robot, atol=1e-6)
        assert np.allclose(p.normal, ref.normal, atol=1e-6)
        assert p.frame_id == rm.model.getFrameId(p.link)
    assert world.truth.min_obstacle_distance() == pytest.approx(pairs[0].distance)


def test_an_obstacle_hitting_the_arm_is_a_collision_event(make_world):
    world = make_world()
    rm = world.robot_model
    rm.update(world.truth.joint_positions())
    A, B = rm.capsules.world_segments()
    i = rm.capsules.links.index("right_upper_elbow")
    c = 0.5 * (A[i] + B[i])
    away = c + np.array([0.0, -0.6, 0.0])
    obs = [{"name": "fist", "shape": "box", "size": [0.04, 0.04, 0.04], "path": [
        {"t": 0.0, "pos": away.tolist()}, {"t": 0.5, "pos": away.tolist()},
        {"t": 1.0, "pos": c.tolist()}, {"t": 1.2, "pos": c.tolist()},
        {"t": 1.7, "pos": away.tolist()}]}]
    world = make_world(obstacles=obs)
    world.robot.clock.sleep_until(2.0)
    hit = world.truth.events.first("collision")
    ends = world.truth.events.of("collision_end")
    assert hit is not None and hit.detail["obstacle"] == "fist"
    assert hit.detail["link"].startswith("right_") and 0.5 < hit.time < 1.0
    assert ends and ends[-1].time > 1.2
    assert len(ends) == len(world.truth.events.of("collision"))   # every contact ended
    assert world.truth.history()["min_distance"].min() < 0.0


def test_a_link_between_two_obstacles_gets_a_pair_from_each(make_world):
    """Two balls on either side of the forearm: per link and obstacle (the
    default) the link has a pair from each, with opposite normals, each equal to
    the controller's capsule distance to that ball alone; per link only the
    nearer one (which would push the link into the other)."""
    world = make_world()
    rm = world.robot_model
    rm.update(world.truth.joint_positions())
    A, B = rm.capsules.world_segments()
    i = rm.capsules.links.index("right_upper_forearm")
    mid = 0.5 * (A[i] + B[i])
    side = np.cross(B[i] - A[i], [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    r = rm.capsules.radius[i]
    near, far = mid + (r + 0.10) * side, mid - (r + 0.14) * side
    obs = [{"name": n, "shape": "sphere", "size": [0.03], "path": [{"t": 0, "pos": c.tolist()}]}
           for n, c in (("near", near), ("far", far))]
    world = make_world(obstacles=obs)
    both = [p for p in world.truth.closest_pairs(0.5) if p.link == "right_upper_forearm"]
    one = [p for p in world.truth.closest_pairs(0.5, per="link")
           if p.link == "right_upper_forearm"]
    assert len(both) == 2 and len(one) == 1
    ref = {n: {p.link: p for p in rm.capsules.closest_pairs(c[None, :])}["right_upper_forearm"]
           for n, c in (("near", near), ("far", far))}
    assert both[0].distance == pytest.approx(ref["near"].distance - 0.03, abs=1e-6)
    assert both[1].distance == pytest.approx(ref["far"].distance - 0.03, abs=1e-6)
    assert np.dot(both[0].normal, both[1].normal) < -0.9          # pushed from both sides
    assert one[0].distance == pytest.approx(both[0].distance)
    with pytest.raises(ValueError, match="per must be"):
        world.truth.closest_pairs(0.5, per="capsule")


def test_an_obstacle_striking_the_box_is_an_obstacle_box_event_not_a_collision(make_world):
    """A ball driven down onto the box's top face (the box on its stand, held by
    no one) and back up: the world says it struck the box, when, with what
    force, and that it left; the arm was not touched, so no collision."""
    world = make_world()
    c, R = world.truth.box_pose()
    top = c + R @ np.array([0.0, 0.0, 0.10])           # the 20 cm box's top face
    ball = 0.03
    above, pressed = top + [0.0, 0.0, 0.25], top + [0.0, 0.0, ball - 0.004]
    obs = [{"name": "fist", "shape": "sphere", "size": [ball], "path": [
        {"t": 0.0, "pos": above.tolist()}, {"t": 0.3, "pos": above.tolist()},
        {"t": 0.8, "pos": pressed.tolist()}, {"t": 1.0, "pos": pressed.tolist()},
        {"t": 1.4, "pos": above.tolist()}]}]
    world = make_world(obstacles=obs)
    world.robot.clock.sleep_until(1.6)
    ev = world.truth.events
    hit = ev.first("obstacle_box")
    assert hit is not None and hit.detail["obstacle"] == "fist"
    assert 0.3 < hit.time < 0.8 and hit.detail["force"] > 0.0
    ends = ev.of("obstacle_box_end")
    assert ends and 1.0 < ends[-1].time < 1.4
    assert len(ends) == len(ev.of("obstacle_box"))         # every contact ended
    assert ev.first("collision") is None

