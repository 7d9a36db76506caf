"""Stage 5: clusters and outlier rejection (wbc.perception.segment)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wbc.perception.segment import NOISE, Segmenter, label_components, label_dbscan
from wbc.perception.voxel import VoxelGrid


def _blob(c, r, n, rng):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return np.asarray(c) + r * v


def test_two_separate_objects_give_two_clusters_and_noise_is_rejected():
    rng = np.random.default_rng(0)
    P = np.vstack([_blob([0, 0, 0], 0.06, 4000, rng), _blob([0.3, 0, 0], 0.05, 3000, rng),
                   rng.uniform(-1, 1, (30, 3))])                  # scattered phantom readings
    vox = VoxelGrid(0.02, min_points=1).downsample(P)
    seg = Segmenter(min_voxels=3, min_points=8)
    lab = seg.labels(vox)
    cl = seg.clusters(vox.subset(lab >= 0), lab[lab >= 0])
    assert len(cl) == 2
    assert np.linalg.norm(cl[0].centroid - [0, 0, 0]) < 0.02       # biggest first
    assert np.linalg.norm(cl[1].centroid - [0.3, 0, 0]) < 0.02
    far = np.linalg.norm(vox.points, axis=1) > 0.1
    far &= np.linalg.norm(vox.points - [0.3, 0, 0], axis=1) > 0.1
    assert np.all(lab[far] == NOISE)


def test_touching_objects_are_one_cluster_and_a_gap_splits_them():
    ijk = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [4, 0, 0], [5, 0, 0], [6, 1, 1]])
    assert label_components(ijk, 26).tolist() == [0, 0, 0, 1, 1, 1]
    assert label_components(ijk, 6).tolist() == [0, 0, 0, 1, 1, 2]
    assert label_components(ijk, 26, gap=2).tolist() == [0] * 6


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([(6, 1), (18, 1), (26, 1), (6, 2), (26, 2)]))
def test_components_and_dbscan_agree(seed, cg):
    conn, gap = cg
    rng = np.random.default_rng(seed)
    ijk = np.unique(rng.integers(0, 8, (60, 3)), axis=0)
    np.testing.assert_array_equal(label_components(ijk, conn, gap), label_dbscan(ijk, conn, gap))


def test_methods_give_identical_clusters_on_points():
    rng = np.random.default_rng(5)
    P = np.vstack([_blob([0, 0, 0], 0.05, 2000, rng), _blob([0.2, 0.1, 0], 0.04, 2000, rng)])
    vox = VoxelGrid(0.02).downsample(P)
    a = Segmenter("components").labels(vox)
    b = Segmenter("dbscan").labels(vox)
    np.testing.assert_array_equal(a, b)


def test_bad_method_is_refused():
    with pytest.raises(ValueError):
        Segmenter("kmeans")
