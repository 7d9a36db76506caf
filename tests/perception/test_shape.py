"""Stage 5b (wbc.perception.shape): the hidden side of a cluster, one view."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.perception import synthetic as syn
from wbc.perception.distance import closest_pairs
from wbc.perception.shape import Shape, cluster_pixels, fit_shape, segment_segment, shape_distances
from wbc.perception.voxel import VoxelGrid

from .conftest import CAM_POS, camera, elbow_ball, scene_frame


def _brute(A, B, C, D, n=401):
    s = np.linspace(0, 1, n)
    P = A + s[:, None] * (B - A)
    Q = C + s[:, None] * (D - C)
    return np.min(np.linalg.norm(P[:, None] - Q[None], axis=2))


def test_segment_segment_closest_points_match_brute_force():
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    C, D = rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    B[0] = A[0]                              # a point against segments
    D[1] = C[1]                              # segments against a point
    C[2], D[2] = A[3] + [0, 0, 1], B[3] + [0, 0, 1]     # parallel
    s, t = segment_segment(A, B, C, D)
    assert np.all((s >= 0) & (s <= 1) & (t >= 0) & (t <= 1))
    P = A[:, None] + s[..., None] * (B - A)[:, None]
    Q = C[None] + t[..., None] * (D - C)[None]
    got = np.linalg.norm(P - Q, axis=2)
    for i in range(len(A)):
        for k in range(len(C)):
            ref = _brute(A[i], B[i], C[k], D[k])       # sampled: an upper bound
            step = (np.linalg.norm(B[i] - A[i]) + np.linalg.norm(D[k] - C[k])) / 400
            assert ref - step <= got[i, k] <= ref + 1e-9


def test_shape_pairs_are_exact_capsule_distances(robot, perception, q_grasp):
    sf = perception.self_filter
    sf.update(q_grasp)
    k = sf.arm.links.index("right_upper_forearm")
    mid = 0.5 * (sf.A[k] + sf.B[k])
    sh = Shape(0, "capsule", mid + [0.0, -0.25, 0.0], mid + [0.1, -0.25, 0.1], 0.045)
    pairs = closest_pairs(sf.arm.links, sf.arm.frame_ids, sf.A, sf.B, sf.arm.radius,
                          np.zeros((0, 3)), None, "link", 0.5, shapes=[sh])
    d, _, _ = shape_distances(sf.A, sf.B, sf.arm.radius, [sh])
    assert pairs[0].distance == pytest.approx(d.min())
    for p in pairs:
        assert np.linalg.norm(p.p_robot - p.p_obstacle) == pytest.approx(p.distance, abs=1e-9)
        assert np.linalg.norm(p.normal) == pytest.approx(1.0)
        # p_obj is on the obstacle's surface
        s, _ = segment_segment(sh.a[None], sh.b[None], p.p_obstacle[None], p.p_obstacle[None])
        axis_pt = sh.a + s[0, 0] * (sh.b - sh.a)
        assert np.linalg.norm(p.p_obstacle - axis_pt) == pytest.approx(sh.radius, abs=1e-9)
    # points and solids together: per link the nearer of both
    far_pt = mid + np.array([0.0, -0.35, 0.0])
    both = closest_pairs(sf.arm.links, sf.arm.frame_ids, sf.A, sf.B, sf.arm.radius,
                         far_pt[None], None, "link", 0.5, shapes=[sh])
    assert both[0].distance == pytest.approx(pairs[0].distance)
    none = Shape(0, "none", mid, mid, 0.0)
    only = closest_pairs(sf.arm.links, sf.arm.frame_ids, sf.A, sf.B, sf.arm.radius,
                         far_pt[None], None, "link", 0.5, shapes=[none])
    assert only[0].distance > both[0].distance


def _pixels(shapes, width=320, sigma=0.0015, seed=0):
    K, pose = camera(width)
    z = syn.render(K, pose, shapes)
    d = syn.sensor(z, K, np.random.default_rng(seed), sigma=sigma, dropout=0.01)
    return syn.frame(d, K, pose).points_world(), pose[:3, 3]


@pytest.mark.parametrize("radius", [0.04, 0.06])
def test_sphere_fit_recovers_the_hidden_centre_and_radius(radius):
    c = np.array([0.45, -0.80, 0.35])
    P, cam = _pixels([syn.Sphere(c, radius)])
    sh = fit_shape(P, cam)
    assert sh.kind == "sphere"
    assert sh.radius == pytest.approx(radius, abs=0.004)
    assert np.linalg.norm(sh.a - c) < 0.008
    # the visible points lie on the near side only: their centroid is well in front
    assert np.linalg.norm(P.mean(axis=0) - c) > 0.5 * radius


def test_capsule_fit_recovers_the_axis_seen_obliquely():
    """The scenario's forearm: 4.5 cm radius, axis along x, seen ~25 deg off its axis."""
    a, b, r = np.array([0.29, -0.76, 0.38]), np.array([0.55, -0.76, 0.38]), 0.045
    P, cam = _pixels([syn.Capsule(a, b, r)])
    sh = fit_shape(P, cam)
    assert sh.kind == "capsule"
    assert sh.radius == pytest.approx(r, abs=0.004)
    ax = (sh.b - sh.a) / np.linalg.norm(sh.b - sh.a)
    assert abs(ax @ [1.0, 0.0, 0.0]) > np.cos(np.radians(4.0))
    # the axis line passes within 8 mm of the true one, at both ends
    for p in (a, b):
        q = sh.a + ((p - sh.a) @ ax) * ax
        assert np.linalg.norm(q - p) < 0.008
    # the hidden far end (away from the camera, x small) is covered
    lo = min(sh.a[0], sh.b[0]) - sh.radius
    assert lo < a[0] - r + 0.01


def test_too_wide_or_too_small_clusters_are_not_completed():
    P, cam = _pixels([syn.Box([0.45, -0.80, 0.35], [0.02, 0.30, 0.30])])     # a wall
    assert fit_shape(P, cam, radius_max=0.15).kind == "none"
    assert fit_shape(P[:5], cam, min_points=8).kind == "none"


def test_cluster_pixels_are_the_voxels_pixels_and_their_sparse_neighbours():
    grid = VoxelGrid(0.02, 8192, 2)
    rng = np.random.default_rng(0)
    dense = rng.uniform([0.0, 0.0, 0.0], [0.08, 0.04, 0.04], size=(400, 3))
    sparse = np.array([[0.085, 0.01, 0.01]])                 # a lone pixel beyond the edge
    other = rng.uniform([0.0, 0.045, 0.0], [0.04, 0.06, 0.04], size=(100, 3))  # kept voxels
    xyz = np.ascontiguousarray(np.vstack([dense, sparse, other]).T.astype(np.float32))
    vox = grid.downsample_xyz(xyz)
    mine = vox.points[:, 1] < 0.04
    pix = cluster_pixels(xyz, vox.ijk[mine], np.zeros(int(mine.sum()), int), vox.size, 1, 2)
    assert len(pix) == 1
    got = pix[0]
    assert len(got) == len(dense) + 1                         # + the sparse edge pixel
    assert np.all(got[:, 1] < 0.045)                          # none of the other object's


def test_ball_between_camera_and_elbow_synthetic(robot, perception, q_grasp):
    """The ball hides its side facing the arm: visible points alone are a radius
    or more too far; the completed ball is within 1 cm (synthetic frames)."""
    sf = perception.self_filter
    sf.update(q_grasp)
    k = sf.arm.links.index("right_upper_forearm")
    A, B, r = sf.A[k], sf.B[k], sf.arm.radius[k]
    P = A + 0.3 * (B - A)
    ax = (B - A) / np.linalg.norm(B - A)
    n = np.asarray(CAM_POS) - P
    n -= (n @ ax) * ax
    n /= np.linalg.norm(n)
    gap, rad = 0.10, 0.05
    c = P + n * (r + gap + rad)
    f = scene_frame(perception, q_grasp, [syn.Sphere(c, rad)])
    res = perception.update(f, q_grasp)
    truth = shape_distances(sf.A, sf.B, sf.arm.radius, [Shape(0, "sphere", c, c, rad)])[0].min()
    assert len(res.clusters) == 1 and res.shapes[0].kind == "sphere"
    assert abs(res.min_distance - truth) < 0.01, (res.min_distance, truth)
    d_visible = min(p.distance for p in closest_pairs(
        sf.arm.links, sf.arm.frame_ids, sf.A, sf.B, sf.arm.radius, res.points))
    assert d_visible - truth > 0.03
    # near side in view (the existing setup): completion does not make it worse
    c2, rad2 = elbow_ball(perception, q_grasp, 0.10)
    res2 = perception.update(scene_frame(perception, q_grasp, [syn.Sphere(c2, rad2)]), q_grasp)
    t2 = shape_distances(sf.A, sf.B, sf.arm.radius, [Shape(0, "sphere", c2, c2, rad2)])[0].min()
    assert abs(res2.min_distance - t2) < 0.01
