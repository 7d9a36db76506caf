"""The pipeline on rendered frames of known scenes (the simulated world's Kinect).

Frames come from :mod:`wbc.world` (MuJoCo offscreen rendering of the robot's
visual meshes, box, partner, stand, obstacles, with the camera's Kinect noise
model); the ground truth from :class:`wbc.world.world.GroundTruth`.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from wbc.perception.pipeline import Perception
from wbc.perception.source import PerceptionSource
from wbc.perception.tracker import FrameStatus

from .conftest import CONFIG, ROOT, elbow_ball, random_q

BASE = yaml.safe_load((ROOT / "scenarios" / "default.yaml").read_text())


def world(**changes):
    from wbc.world.camera import RendererUnavailable
    from wbc.world.scenario import scenario_from_dict
    from wbc.world.world import World

    sc = copy.deepcopy(BASE)
    for k, v in changes.items():
        sc[k] = v if not isinstance(v, dict) else {**sc.get(k, {}), **v}
    w = World(scenario_from_dict(sc, ROOT / "scenarios" / "test_perception.yaml"))
    try:
        _ = w.camera.renderer
    except RendererUnavailable as exc:
        pytest.skip(f"no headless OpenGL: {exc}")
    return w


def first_frame(w, t: float = 0.04):
    w.step_until(t)
    f = w.robot.depth_frame()
    assert f is not None
    return f, w.truth.joint_positions()


@pytest.fixture(scope="module")
def perc():
    from wbc.robot import load_robot

    return Perception(load_robot(ROOT / "robots" / "baxter.yaml"), CONFIG)


def test_default_scene_box_partner_and_stand_give_no_obstacle(perc):
    w = world()
    f, q = first_frame(w)
    res = perc.update(f, q)
    assert res.counts["self_filter"] > 100, "box, hands and stand are in view"
    assert res.clusters == [] and res.pairs == []
    w.close()


def _ball_scene(center, radius):
    """The default scene with one still ball (world, m): (world, first frame, q)."""
    obst = [{"name": "ball", "shape": "sphere", "size": [radius],
             "path": [{"t": 0.0, "pos": list(map(float, center))}]}]
    w = world(obstacles=obst)
    f, q = first_frame(w)
    return w, f, q


def test_sphere_near_the_elbow_within_15_mm_of_ground_truth(perc):
    q0 = np.array([BASE["robot"]["q0"][n] for n in perc.robot.joint_names])
    for gap in (0.07, 0.14):
        c, rad = elbow_ball(perc, q0, gap)
        w, f, q = _ball_scene(c, rad)
        res = perc.update(f, q)
        truth = w.truth.min_obstacle_distance(1.0)
        assert len(res.clusters) == 1
        assert abs(res.min_distance - truth) < 0.015, (res.min_distance, truth)
        gt = w.truth.closest_pairs(1.0)[0]
        assert res.pairs[0].link in {p.link for p in w.truth.closest_pairs(truth + 0.03)}
        assert np.linalg.norm(res.pairs[0].p_obstacle - gt.p_obstacle) < 0.05
        w.close()


def _between(perc, q, gap, radius):
    """A ball ``gap`` m from the right_upper_forearm capsule, on the camera's side:
    its side facing the arm is hidden."""
    sf = perc.self_filter
    sf.update(q)
    k = sf.arm.links.index("right_upper_forearm")
    A, B, r = sf.A[k], sf.B[k], sf.arm.radius[k]
    P = A + 0.3 * (B - A)
    ax = (B - A) / np.linalg.norm(B - A)
    n = np.array(BASE["camera"]["pos"], float) - P
    n -= (n @ ax) * ax
    return P + n / np.linalg.norm(n) * (r + gap + radius)


def _visible_only(perc):
    cfg = perc.config.model_copy(deep=True)
    cfg.shape.method = "none"
    return Perception(perc.robot, cfg)


def test_ball_between_camera_and_elbow_within_15_mm_of_ground_truth(perc):
    """One view: the visible points alone are ~a radius too far; the completed
    ball is within 1.5 cm (measured: < 5 mm for radii 4-6 cm, gaps 6-15 cm)."""
    q0 = np.array([BASE["robot"]["q0"][n] for n in perc.robot.joint_names])
    vis = _visible_only(perc)
    for gap, rad in ((0.06, 0.05), (0.10, 0.04), (0.10, 0.06)):
        c = _between(perc, q0, gap, rad)
        w, f, q = _ball_scene(c, rad)
        res = perc.update(f, q)
        truth = w.truth.min_obstacle_distance(1.0)
        assert len(res.clusters) == 1 and res.shapes[0].kind == "sphere"
        assert abs(res.min_distance - truth) < 0.015, (gap, rad, res.min_distance, truth)
        assert abs(res.shapes[0].radius - rad) < 0.008
        assert vis.update(f, q).min_distance - truth > 0.03
        w.close()


def test_scenario_forearm_at_its_closest_within_15_mm_of_ground_truth(perc):
    """scenarios/default.yaml's forearm at 4-5 s, its elbow side hidden from the
    camera (visible points alone: 5-8 cm too far)."""
    vis = _visible_only(perc)
    # no box: without the controller holding it, it would slide out of its region
    w = world(box={"placement": {"pos": [-2.5, 2.5, 0.0]}, "support": False})
    for t in (4.2, 4.6):
        f, q = first_frame(w, t)
        res = perc.update(f, q)
        truth = w.truth.min_obstacle_distance(1.0)
        assert len(res.clusters) == 1 and res.shapes[0].kind == "capsule"
        assert abs(res.shapes[0].radius - 0.045) < 0.008
        assert abs(res.min_distance - truth) < 0.015, (t, res.min_distance, truth)
        assert vis.update(f, q).min_distance - truth > 0.03
    w.close()


def test_robot_alone_gives_no_obstacle_at_random_poses(perc):
    rng = np.random.default_rng(7)
    names = perc.robot.joint_names
    far = {"placement": {"pos": [-2.5, 2.5, 0.0]}, "support": False}    # box out of view
    for _ in range(3):
        q = random_q(perc.robot, rng, shrink=0.7)
        w = world(box=far, robot={"q0": dict(zip(names, q.tolist(), strict=True))})
        f, qm = first_frame(w)
        res = perc.update(f, qm)
        assert res.counts["voxel"] > 300
        assert res.clusters == [], [(c.centroid, c.support) for c in res.clusters]
        w.close()


def test_two_obstacles_give_two_clusters(perc):
    q0 = np.array([BASE["robot"]["q0"][n] for n in perc.robot.joint_names])
    c, rad = elbow_ball(perc, q0, 0.10)
    obst = [{"name": "ball", "shape": "sphere", "size": [rad],
             "path": [{"t": 0.0, "pos": c.tolist()}]},
            {"name": "arm", "shape": "capsule", "size": [0.045, 0.12],
             "path": [{"t": 0.0, "pos": [0.45, -0.85, 0.55], "rpy": [1.2, 0.0, 0.0]}]}]
    w = world(obstacles=obst)
    f, q = first_frame(w)
    res = perc.update(f, q)
    assert len(res.clusters) == 2
    poses = [p for p, _ in w.truth.obstacle_poses().values()]
    for p in poses:
        assert min(np.linalg.norm(cl.centroid - p) for cl in res.clusters) < 0.1
    w.close()


def test_heavy_noise_and_missing_pixels_give_no_phantom_obstacle(perc):
    noise = {"noise": {"dropout": 0.25, "axial": [0.004, 0.004, 0.4], "lateral_px": 1.5}}
    w = world(camera=noise)
    for t in (0.04, 0.2, 0.4):
        f, q = first_frame(w, t)
        res = perc.update(f, q)
        assert res.clusters == [], t
    w.close()


def test_stand_of_the_default_scene_is_inside_the_declared_fixture(perc):
    """tasks/perception.yaml's `static` stand matches scenarios/default.yaml."""
    import mujoco

    from wbc.world.scenario import load_scenario
    from wbc.world.world import World

    w = World(load_scenario(ROOT / "scenarios" / "default.yaml"), camera=False)
    g = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_GEOM, "stand")
    c, h = w.data.geom_xpos[g], w.model.geom_size[g]
    st = perc.config.static[0]
    assert np.all(np.abs(c - st.center) + h <= np.asarray(st.half_extents) + 0.02 + 1e-9)


def test_closed_loop_source_with_camera_dropout_slows_then_stops(perc):
    """Through the robot interface: 30 Hz frames, 100 Hz ticks, a dropout from 0.3 s."""
    q0 = np.array([BASE["robot"]["q0"][n] for n in perc.robot.joint_names])
    c, rad = elbow_ball(perc, q0, 0.10)
    obst = [{"name": "ball", "shape": "sphere", "size": [rad],
             "path": [{"t": 0.0, "pos": c.tolist()}]}]
    w = world(obstacles=obst, camera={"dropouts": [[0.3, 2.0]]})
    src = PerceptionSource(w.robot, perc)
    states = []
    t = 0.0
    while t < 0.95:
        js = w.robot.joint_state()
        src.pairs(js.t, js.q)
        states.append(src.state)
        w.robot.command(js.q)
        t = round(t + 0.01, 10)
        w.robot.clock.sleep_until(t)
    fresh = [s for s in states if 0.05 < s.t < 0.3]
    assert fresh and all(s.status == FrameStatus.FRESH and s.speed_scale == 1.0 for s in fresh)
    assert 8 <= sum(s.new_frame for s in states) <= 11            # 30 Hz until 0.3 s
    truth = w.truth.min_obstacle_distance(1.0)
    assert abs(fresh[-1].min_distance - truth) < 0.015
    stale = [s for s in states if s.status == FrameStatus.STALE]
    assert stale and all(0.0 < s.speed_scale < 1.0 and s.pairs for s in stale)
    assert states[-1].status == FrameStatus.STOP and states[-1].must_stop
    assert states[-1].pairs and states[-1].min_distance < fresh[-1].min_distance
    w.close()
