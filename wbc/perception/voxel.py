"""Stage 2: voxel-grid downsampling to a bounded number of points (NOTES.md section 4).

Points (world frame, m) are binned on the world-aligned lattice of edge ``size``
(voxel ``(i, j, k) = floor(p / size)``, so a voxel is the same region of space
from frame to frame); each occupied voxel becomes one point, the centroid of
its points, weighted by their number (``counts``: pixels behind the voxel).
Voxels with fewer than ``min_points`` pixels are dropped: a lone pixel is more
likely a noisy reading (a flying pixel at a depth edge, a speckle) than a
surface, which the sensor sees as a patch of pixels.

Binning is voxel hashing into a dense index over the points' bounding box,
reduced with ``np.bincount`` (O(N), no sort); when that box holds too many
cells, a sort-based ``np.unique`` takes over.  If more than ``max_points``
voxels are occupied, the lattice is coarsened by powers of two (voxel
``(i, j, k) // 2``, weights kept) until they fit: the bound holds at any scene,
and the points stay spread over the whole view rather than truncated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: largest dense index for the bincount path (cells)
DENSE_CELLS = 1 << 23


@dataclass(frozen=True)
class Voxels:
    """Downsampled points.

    ``points`` (M, 3) float64 centroids (m, world); ``counts`` (M,) pixels per
    voxel; ``ijk`` (M, 3) int64 lattice coordinates at the effective ``size``
    (m), which is the configured size times ``2**level``; ``n_in``: points in.
    """

    points: np.ndarray
    counts: np.ndarray
    ijk: np.ndarray
    size: float
    level: int
    n_in: int

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, keep: np.ndarray) -> Voxels:
        """The voxels selected by the boolean mask or index array ``keep``."""
        return Voxels(self.points[keep], self.counts[keep], self.ijk[keep], self.size,
                      self.level, self.n_in)


def _reduce(ijk: np.ndarray, sums: np.ndarray, counts: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge rows with equal ``ijk``: (unique ijk, summed sums, summed counts)."""
    lo = ijk.min(axis=0)
    rel = ijk - lo
    dims = rel.max(axis=0) + 1
    ncell = int(dims[0]) * int(dims[1]) * int(dims[2])
    key = (rel[:, 0] * dims[1] + rel[:, 1]) * dims[2] + rel[:, 2]
    if ncell <= DENSE_CELLS:
        c = np.bincount(key, weights=counts, minlength=0)
        occ = np.flatnonzero(c)
        s = np.empty((len(occ), 3))
        for a in range(3):
            s[:, a] = np.bincount(key, weights=sums[:, a])[occ]
        kk = occ
        cnt = c[occ]
    else:
        kk, inv = np.unique(key, return_inverse=True)
        cnt = np.bincount(inv, weights=counts)
        s = np.empty((len(kk), 3))
        for a in range(3):
            s[:, a] = np.bincount(inv, weights=sums[:, a])
    k = kk % dims[2]
    j = (kk // dims[2]) % dims[1]
    i = kk // (dims[1] * dims[2])
    return np.stack([i, j, k], axis=1) + lo, s, cnt


class VoxelGrid:
    """Voxel-grid filter (see the module docstring): ``size`` (m), ``max_points``,
    ``min_points`` (pixels per voxel)."""

    def __init__(self, size: float = 0.02, max_points: int = 4096, min_points: int = 1) -> None:
        if not size > 0:
            raise ValueError(f"voxel size must be positive, got {size}")
        self.size = float(size)
        self.max_points = int(max_points)
        self.min_points = int(min_points)

    def downsample(self, points: np.ndarray) -> Voxels:
        """Voxel centroids of ``points`` ((N, 3), m, world)."""
        P = np.asarray(points)
        return self.downsample_xyz(np.ascontiguousarray(P.reshape(-1, 3).T))

    def downsample_xyz(self, xyz: np.ndarray) -> Voxels:
        """Voxel centroids of the points ``xyz`` ((3, N), m, world: coordinates in
        rows, as :class:`wbc.perception.cloud.Cloud` holds them)."""
        xyz = np.ascontiguousarray(xyz)
        n = xyz.shape[1]
        if n == 0:
            return Voxels(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3), np.int64),
                          self.size, 0, 0)
        I = np.floor(xyz * np.float32(1.0 / self.size)).astype(np.int64)
        lo = I.min(axis=1)
        dims = I.max(axis=1) - lo + 1
        ncell = int(dims[0]) * int(dims[1]) * int(dims[2])
        key = ((I[0] - lo[0]) * dims[1] + (I[1] - lo[1])) * dims[2] + (I[2] - lo[2])
        mp = self.min_points
        if ncell <= DENSE_CELLS:
            c = np.bincount(key)
            kk = np.flatnonzero(c >= mp)
            lut = np.empty(len(c), dtype=np.int64)
            lut[kk] = np.arange(len(kk))
            if mp > 1:
                sel = c[key] >= mp
                inv = lut[key[sel]]
                xs = np.compress(sel, xyz, axis=1)
            else:
                inv, xs = lut[key], xyz
            cnt = c[kk].astype(float)
        else:
            kk, inv, c = np.unique(key, return_inverse=True, return_counts=True)
            sel = c[inv] >= mp
            keep = c >= mp
            lut = np.cumsum(keep) - 1
            inv = lut[inv[sel]]
            xs = np.compress(sel, xyz, axis=1)
            kk, cnt = kk[keep], c[keep].astype(float)
        s = np.empty((len(kk), 3))
        for a in range(3):
            s[:, a] = np.bincount(inv, weights=xs[a], minlength=len(kk))
        vk = kk % dims[2]
        vj = (kk // dims[2]) % dims[1]
        vi = kk // (dims[1] * dims[2])
        vijk = np.stack([vi, vj, vk], axis=1) + lo
        level = 0
        while len(cnt) > self.max_points:
            level += 1
            vijk, s, cnt = _reduce(vijk // 2, s, cnt)
        pts = s / cnt[:, None] if len(cnt) else np.zeros((0, 3))
        return Voxels(pts, cnt, vijk, self.size * 2 ** level, level, n)
