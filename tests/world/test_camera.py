"""The Kinect-like depth camera: sees a known obstacle where it is, within the noise model."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.interface import depth_to_points

CAM = {"width": 160, "height": 120, "pos": [2.2, -1.6, 0.55], "look_at": [0.55, -0.45, 0.2]}


def sphere_center(dist: float = 1.5) -> np.ndarray:
    p, a = np.array(CAM["pos"]), np.array(CAM["look_at"])
    return p + dist * (a - p) / np.linalg.norm(a - p)


def sphere_world(make_world, radius: float = 0.1, dist: float = 1.5, **cam):
    c = sphere_center(dist)
    obs = [{"name": "ball", "shape": "sphere", "size": [radius],
            "path": [{"t": 0, "pos": c.tolist()}]}]
    return make_world(camera_on=True, visual_meshes=False, obstacles=obs,
                      camera={**CAM, **cam}), c


def test_intrinsics_and_pose_follow_the_pinhole_model(make_world):
    world, c = sphere_world(make_world)
    frame = world.robot.depth_frame()
    K = frame.intrinsics
    assert (K.width, K.height) == (160, 120)
    assert K.fy == pytest.approx(60 / np.tan(np.radians(45 / 2)))
    assert K.fx == K.fy and (K.cx, K.cy) == (79.5, 59.5)
    R = frame.pose[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    # the optical axis (z) looks at look_at; image rows go down (y ~ -world z)
    f = np.array(CAM["look_at"]) - np.array(CAM["pos"])
    assert np.allclose(R[:, 2], f / np.linalg.norm(f))
    assert R[2, 1] < 0
    # the sphere's centre projects to the image centre: its depth there is dist - r
    z = world.truth.true_depth()
    assert z[59:61, 79:81].mean() == pytest.approx(1.5 - 0.1, abs=0.002)


def test_noise_free_depth_is_the_scene_geometry(make_world):
    world, c = sphere_world(make_world)
    frame = world.robot.depth_frame()
    z = world.truth.true_depth()
    pts = depth_to_points(np.where(np.isfinite(z), z, np.nan), frame.intrinsics, frame.pose)
    near = np.abs(np.linalg.norm(pts - c, axis=1) - 0.1) < 0.02
    assert near.sum() > 200
    err = np.linalg.norm(pts[near] - c, axis=1) - 0.1
    assert np.max(np.abs(err)) < 0.0015                # rendering is exact to ~1 mm


def test_point_cloud_sees_the_obstacle_within_the_noise_model(make_world):
    world, c = sphere_world(make_world)
    robot = world.robot
    z_true = world.truth.true_depth()
    frame = robot.depth_frame()
    K = frame.intrinsics
    # pixels that see the sphere's face (not its rim, where lateral noise and
    # grazing rays dominate), from the noise-free image
    v, u = np.nonzero(np.isfinite(z_true))
    P = depth_to_points(z_true, K, frame.pose)
    on = np.abs(np.linalg.norm(P - c, axis=1) - 0.1) < 0.002
    centre_px = np.hypot(u - K.cx, v - K.cy)
    face = on & (centre_px < 0.6 * K.fy * 0.1 / 1.4)
    residual, missing = [], 0
    for _ in range(5):                                  # five frames
        robot.clock.sleep_until(robot.clock.now() + 1 / 30)
        d = robot.depth_frame().depth
        zz = d[v[face], u[face]]
        missing += int(np.isnan(zz).sum())
        ok = np.isfinite(zz)
        pts = depth_to_points(np.where(np.isnan(d), np.nan, d), K, frame.pose)
        pv = np.full((K.height, K.width, 3), np.nan)
        vv, uu = np.nonzero(np.isfinite(d))
        pv[vv, uu] = pts
        q = pv[v[face][ok], u[face][ok]]
        residual.append(np.linalg.norm(q - c, axis=1) - 0.1)
    r = np.concatenate(residual)
    sigma = float(world.camera.noise.sigma(1.4))
    assert len(r) > 300
    assert abs(r.mean()) < 3 * sigma / np.sqrt(len(r)) + 0.001
    assert r.std() == pytest.approx(sigma, rel=0.35)
    assert np.mean(np.abs(r) < 4 * sigma) > 0.99        # no outliers on the face
    # about 1 % missing pixels on a plain surface
    assert missing / (5 * face.sum()) == pytest.approx(0.01, abs=0.01)
    # the point cloud finds the sphere where it is (centre fit, known radius)
    pts = np.concatenate([depth_to_points(robot.depth_frame().depth, K, frame.pose)])
    blob = pts[np.linalg.norm(pts - c, axis=1) < 0.2]
    est = blob.mean(axis=0)
    for _ in range(20):                                # Gauss-Newton on |p - x| = r
        dvec = blob - est
        n = np.linalg.norm(dvec, axis=1)
        J = -dvec / n[:, None]
        est = est - np.linalg.lstsq(J, n - 0.1, rcond=None)[0]
    assert np.linalg.norm(est - c) < 0.01


def test_noise_grows_with_distance_and_range_is_enforced(make_world):
    world, _ = sphere_world(make_world)
    noise = world.camera.noise
    assert noise.sigma(1.0) < noise.sigma(2.0) < noise.sigma(3.0)
    assert noise.axial_sigma(2.0) == pytest.approx(0.0012 + 0.0019 * 1.6 ** 2)
    rng = np.random.default_rng(0)
    z = np.full((40, 60), 2.0, dtype=np.float32)
    z[:, :5] = 0.3                                     # too near
    z[:, 5:10] = 5.0                                   # too far
    z[:, 10:15] = np.inf                               # nothing
    out = noise.apply(z, rng)
    assert np.all(np.isnan(out[:, :15]))
    body = out[5:-5, 25:-5]
    assert np.nanstd(body) == pytest.approx(float(noise.sigma(2.0)), rel=0.25)
    # disparity quantisation: readings sit on the 1/8 px disparity grid
    k = noise.cfg.focal_ir * noise.cfg.baseline
    disp = k / body[np.isfinite(body)] / 0.125
    assert np.allclose(disp, np.round(disp), atol=1e-3)


def test_projector_shadow_darkens_the_background_left_of_an_object(make_world):
    world, _ = sphere_world(make_world)
    noise = world.camera.noise
    noise.cfg.dropout = 0.0
    noise.cfg.lateral_px = 0.0
    z = np.full((10, 160), 3.0, dtype=np.float32)
    z[:, 80:100] = 1.0                                  # a near bar in front of a wall
    out = noise.apply(z, np.random.default_rng(1))
    f = noise.cfg.focal_ir * noise.scale * noise.cfg.baseline
    width = f / 1.0 - f / 3.0                            # disparity difference (px)
    dark = np.isnan(out[5, :80])
    assert dark[80 - int(width) + 1:].all() and not dark[:80 - int(width) - 1].any()
    assert not np.isnan(out[5, 100:]).any()


def test_frames_come_at_30_hz_with_latency_and_dropouts(make_world):
    world, _ = sphere_world(make_world, latency=0.05, dropouts=[[0.4, 0.6]])
    robot = world.robot
    seen = {}
    for k in range(1, 100):
        robot.clock.sleep_until(k * 0.01)
        f = robot.depth_frame()
        if f is not None:
            seen.setdefault(f.seq, (f.t, k * 0.01))
    ts = np.array([v[0] for v in seen.values()])
    arrive = np.array([v[1] for v in seen.values()])
    assert robot.depth_frame().t <= robot.clock.now() - 0.05 + 1e-9
    assert np.all(arrive - ts >= 0.05 - 1e-9)
    gaps = np.diff(ts)
    assert np.allclose(gaps[gaps < 0.1], 1 / 30, atol=0.0021)
    assert not np.any((ts >= 0.4) & (ts < 0.6))          # the dropout
    assert np.any(gaps > 0.2)


def test_robot_meshes_are_seen_and_capsules_are_not(make_world):
    world = make_world(camera_on=True, visual_meshes=True)
    z = world.truth.true_depth()
    frame = world.robot.depth_frame()
    K, T = frame.intrinsics, frame.pose
    # the wrist link's origin, seen from the camera: the mesh is there, within ~8 cm
    world.robot_model.update(world.truth.joint_positions())
    p = world.robot_model.frame_pose(world.robot_model.model.getFrameId("right_lower_forearm"))
    pc = T[:3, :3].T @ (p.translation - T[:3, 3])
    u, v = K.fx * pc[0] / pc[2] + K.cx, K.fy * pc[1] / pc[2] + K.cy
    patch = z[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3]
    assert np.isfinite(patch).all()
    assert abs(np.median(patch) - pc[2]) < 0.12
    assert world.camera.renderer.opt.geomgroup[3] == 0
