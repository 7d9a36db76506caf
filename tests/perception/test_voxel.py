"""Stage 2: voxel-grid downsampling (wbc.perception.voxel)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.perception import voxel as vx
from wbc.perception.voxel import VoxelGrid


def _reference(P, size, min_points):
    cells: dict[tuple, list] = {}
    for p in P:
        cells.setdefault(tuple(np.floor(p / size).astype(int)), []).append(p)
    return {k: np.mean(v, axis=0) for k, v in cells.items() if len(v) >= min_points}


@pytest.mark.parametrize("min_points", [1, 3])
def test_centroids_and_counts_match_a_reference(min_points):
    rng = np.random.default_rng(0)
    P = rng.uniform(-0.3, 0.3, (3000, 3)).astype(np.float32)
    v = VoxelGrid(0.05, 100000, min_points).downsample(P)
    ref = _reference(P.astype(float), np.float32(0.05), min_points)
    assert len(v) == len(ref)
    for ijk, p, n in zip(v.ijk, v.points, v.counts, strict=True):
        np.testing.assert_allclose(p, ref[tuple(ijk)], atol=1e-5)
        assert n >= min_points
    assert v.counts.sum() <= len(P) and v.n_in == len(P)


def test_voxels_are_on_a_fixed_world_lattice():
    """The voxel of a point does not depend on the other points."""
    p = np.array([[0.013, -0.021, 0.5]], np.float32)
    far = np.array([[3.0, 2.0, -1.0]], np.float32)
    a = VoxelGrid(0.02).downsample(p)
    b = VoxelGrid(0.02).downsample(np.vstack([p, far]))
    assert tuple(a.ijk[0]) in {tuple(x) for x in b.ijk}
    assert tuple(a.ijk[0]) == (0, -2, 25)


def test_bound_on_the_number_of_points_coarsens_the_grid():
    rng = np.random.default_rng(1)
    P = rng.uniform(-1, 1, (50000, 3)).astype(np.float32)
    v = VoxelGrid(0.02, max_points=500).downsample(P)
    assert len(v) <= 500
    assert v.level >= 1 and v.size == pytest.approx(0.02 * 2 ** v.level)
    assert v.counts.sum() == len(P)                        # nothing lost, only merged
    # centroids still lie in their (coarse) voxels
    assert np.all(np.floor(v.points / v.size + 1e-9).astype(int) == v.ijk)


def test_lone_pixels_are_dropped_by_min_points():
    P = np.array([[0.0, 0.0, 0.0], [0.001, 0.0, 0.0], [0.5, 0.5, 0.5]], np.float32)
    v = VoxelGrid(0.02, min_points=2).downsample(P)
    assert len(v) == 1 and v.counts[0] == 2


def test_sparse_and_dense_paths_agree(monkeypatch):
    rng = np.random.default_rng(2)
    P = rng.uniform(-0.5, 0.5, (4000, 3)).astype(np.float32)
    a = VoxelGrid(0.03, min_points=2).downsample(P)
    monkeypatch.setattr(vx, "DENSE_CELLS", 10)
    b = VoxelGrid(0.03, min_points=2).downsample(P)
    oa, ob = np.lexsort(a.ijk.T), np.lexsort(b.ijk.T)
    np.testing.assert_array_equal(a.ijk[oa], b.ijk[ob])
    np.testing.assert_allclose(a.points[oa], b.points[ob], atol=1e-9)
    np.testing.assert_array_equal(a.counts[oa], b.counts[ob])


def test_empty_input():
    v = VoxelGrid(0.02).downsample(np.zeros((0, 3)))
    assert len(v) == 0 and v.points.shape == (0, 3)
