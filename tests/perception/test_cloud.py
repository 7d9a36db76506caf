"""Stage 1: depth image to world points (wbc.perception.cloud)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wbc.interface import depth_to_points
from wbc.perception import synthetic as syn
from wbc.perception.cloud import DepthProjector

from .conftest import camera


def _frame(width=64, seed=0, nan=0.2):
    K, pose = camera(width)
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.2, 5.0, (K.height, K.width)).astype(np.float32)
    d[rng.random(d.shape) < nan] = np.nan
    return syn.frame(d, K, pose)


def _sorted(P):
    P = np.asarray(P, float)
    return P[np.lexsort(P.T[::-1])]


def test_points_match_the_interface_back_projection_and_invalid_pixels_drop():
    f = _frame()
    K = f.intrinsics
    c = DepthProjector().project(f)
    ok = (f.depth >= K.z_min) & (f.depth <= K.z_max)          # NaN and out of range out
    ref = depth_to_points(np.where(ok, f.depth, np.nan), K, f.pose)
    assert len(c) == int(ok.sum()) == c.n_valid
    np.testing.assert_allclose(_sorted(c.points), _sorted(ref), atol=2e-5)
    assert c.n_pixels == K.width * K.height


def test_a_known_pixel_lands_where_the_pinhole_model_says():
    K, pose = camera(64)
    d = np.full((K.height, K.width), np.nan, np.float32)
    u, v, z = 10, 30, 2.0
    d[v, u] = z
    c = DepthProjector().project(syn.frame(d, K, pose))
    p_cam = np.array([(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z])
    np.testing.assert_allclose(c.points[0], pose[:3, :3] @ p_cam + pose[:3, 3], atol=1e-5)


def test_configured_depth_range_narrows_the_camera_range():
    f = _frame(nan=0.0)
    c = DepthProjector(z_min=1.0, z_max=2.0).project(f)
    z_cam = (c.points - f.pose[:3, 3]) @ f.pose[:3, :3]
    assert z_cam[:, 2].min() >= 1.0 - 1e-5 and z_cam[:, 2].max() <= 2.0 + 1e-5
    assert len(c) == int(((f.depth >= 1.0) & (f.depth <= 2.0)).sum())


@settings(max_examples=25, deadline=None)
@given(st.tuples(*[st.floats(-1.5, 1.5)] * 3), st.tuples(*[st.floats(0.05, 1.5)] * 3),
       st.integers(0, 3))
def test_roi_crop_keeps_exactly_the_points_inside_the_box(c, h, seed):
    f = _frame(seed=seed)
    lo, hi = np.array(c) - h, np.array(c) + h
    full = DepthProjector().project(f).points
    ref = full[np.all((full >= lo) & (full <= hi), axis=1)]
    got = DepthProjector().project(f, lo, hi)
    assert len(got) == len(ref)
    np.testing.assert_allclose(_sorted(got.points), _sorted(ref), atol=1e-6)
    if len(ref):      # the pixel rectangle is conservative and inside the image
        u0, u1, v0, v1 = got.rect
        assert 0 <= u0 < u1 <= f.intrinsics.width and 0 <= v0 < v1 <= f.intrinsics.height


def test_roi_crop_touches_fewer_pixels_for_a_small_box():
    f = _frame(width=320)
    t = f.pose[:3, 3] + 2.0 * f.pose[:3, 2]                 # 2 m in front of the camera
    got = DepthProjector().project(f, t - 0.1, t + 0.1)
    assert got.n_pixels < 0.05 * f.depth.size


def test_box_behind_the_camera_gives_nothing():
    f = _frame()
    t = f.pose[:3, 3] - 1.0 * f.pose[:3, 2]
    assert len(DepthProjector().project(f, t - 0.2, t + 0.2)) == 0


def test_stride_takes_every_nth_pixel():
    f = _frame(nan=0.0)
    K = f.intrinsics
    c = DepthProjector(stride=2).project(f)
    ok = (f.depth >= K.z_min) & (f.depth <= K.z_max)
    assert len(c) == int(ok[::2, ::2].sum())
    ref = depth_to_points(np.where(ok, f.depth, np.nan), K, f.pose, stride=2)
    np.testing.assert_allclose(_sorted(c.points), _sorted(ref), atol=2e-5)
