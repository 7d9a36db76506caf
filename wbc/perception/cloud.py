"""Stage 1: depth image to a world-frame point cloud (NOTES.md section 4, "a Kinect point cloud").

A pixel ``(u, v)`` (column, row) with depth ``z`` (m along the optical axis,
REP 118) back-projects to ``x = (u - cx) z / fx``, ``y = (v - cy) z / fy`` in the
camera *optical* frame (x right, y down, z forward), then to the world frame by
the frame's pose: ``p_world = R p_cam + t`` (:class:`wbc.interface.DepthFrame`).
Pixels without a reading (NaN) or outside the valid depth range are dropped.

Only what can matter is back-projected: given a world-frame box (the region of
interest: the robot's capsules grown by the distance of interest), its eight
corners are projected into the image; the bounding rectangle of their pixels
and the range of their depths bound every pixel that can see a point of the box
(a perspective projection maps the convex box into the convex hull of its
corners' images).  The rest of the image is never touched; the back-projected
points are then tested against the box exactly.  Everything is vectorised
(numpy, float32: the depth's own precision); the world-frame ray of every pixel is
cached per intrinsics and camera pose, so a point is ``t + z * ray``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc.interface import CameraIntrinsics, DepthFrame


@dataclass(frozen=True)
class Cloud:
    """Back-projected points of one frame.

    ``xyz``: (3, N) float32, world frame (m), inside the region of interest
    (coordinates in rows: the layout the voxel stage wants); ``points`` is
    its (N, 3) view.
    ``n_pixels``: pixels examined (the cropped, strided image); ``n_valid``: of
    those, pixels with a reading in the valid depth range; ``rect``: the pixel
    rectangle ``(u0, u1, v0, v1)`` examined (half-open).
    """

    xyz: np.ndarray
    n_pixels: int
    n_valid: int
    rect: tuple[int, int, int, int]

    @property
    def points(self) -> np.ndarray:
        """(N, 3) view of :attr:`xyz` (m, world)."""
        return self.xyz.T

    def __len__(self) -> int:
        return self.xyz.shape[1]


class DepthProjector:
    """Back-projects depth frames (see the module docstring).

    ``stride``: every ``stride``-th row and column; ``z_min``/``z_max``: valid
    depth range (m), default the camera's.
    """

    def __init__(self, stride: int = 1, z_min: float | None = None,
                 z_max: float | None = None) -> None:
        self.stride = int(stride)
        self.z_min = z_min
        self.z_max = z_max
        self._key: tuple[CameraIntrinsics, bytes] | None = None
        self._rays_cache = np.zeros((0, 0, 3), np.float32)

    def _rays(self, K: CameraIntrinsics, pose: np.ndarray) -> np.ndarray:
        """World-frame ray of every pixel, (3, H*W) float32 (row-major pixels):
        ``R [(u-cx)/fx, (v-cy)/fy, 1]``, so that ``p_world = t + z * ray`` (cached
        per intrinsics and pose: a fixed camera computes it once)."""
        key = (K, pose.tobytes())
        if self._key != key:
            xf = (np.arange(K.width) - K.cx) / K.fx
            yf = (np.arange(K.height) - K.cy) / K.fy
            R = np.asarray(pose, float)[:3, :3]
            rays = (R[:, 0, None, None] * xf[None, None, :] + R[:, 1, None, None]
                    * yf[None, :, None] + R[:, 2, None, None])
            self._rays_cache = np.ascontiguousarray(rays.reshape(3, -1), dtype=np.float32)
            self._key = key
        return self._rays_cache

    def depth_range(self, K: CameraIntrinsics) -> tuple[float, float]:
        """Valid depth range (m): the configured one within the camera's."""
        lo = K.z_min if self.z_min is None else max(self.z_min, K.z_min)
        hi = K.z_max if self.z_max is None else min(self.z_max, K.z_max)
        return float(lo), float(hi)

    def pixel_rect(self, frame: DepthFrame, lo: np.ndarray, hi: np.ndarray
                   ) -> tuple[int, int, int, int, float, float] | None:
        """Pixels ``(u0, u1, v0, v1)`` and depths ``(z_lo, z_hi)`` (m) that can see
        the world box ``[lo, hi]``; None if the box is not in view.  The full image
        when the box reaches behind the camera."""
        K = frame.intrinsics
        zlo, zhi = self.depth_range(K)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])], dtype=float)
        R, t = frame.pose[:3, :3], frame.pose[:3, 3]
        pc = (corners - t) @ R                               # optical frame
        z = pc[:, 2]
        if z.max() < zlo:
            return None
        zlo, zhi = max(zlo, float(z.min())), min(zhi, float(z.max()))
        if zhi < zlo:
            return None
        if z.min() <= 1e-3:
            return 0, K.width, 0, K.height, zlo, zhi
        u = K.fx * pc[:, 0] / z + K.cx
        v = K.fy * pc[:, 1] / z + K.cy
        u0, u1 = max(0, int(np.floor(u.min()))), min(K.width, int(np.ceil(u.max())) + 1)
        v0, v1 = max(0, int(np.floor(v.min()))), min(K.height, int(np.ceil(v.max())) + 1)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, u1, v0, v1, zlo, zhi

    def project(self, frame: DepthFrame, lo: np.ndarray | None = None,
                hi: np.ndarray | None = None) -> Cloud:
        """World points (m) of the valid pixels of ``frame`` inside the world box
        ``[lo, hi]`` (the whole view when no box is given)."""
        K = frame.intrinsics
        s = self.stride
        if lo is None or hi is None:
            zlo, zhi = self.depth_range(K)
            rect = (0, K.width, 0, K.height, zlo, zhi)
        else:
            rect = self.pixel_rect(frame, np.asarray(lo, float), np.asarray(hi, float))
            if rect is None:
                return Cloud(np.zeros((3, 0), np.float32), 0, 0, (0, 0, 0, 0))
        u0, u1, v0, v1, zlo, zhi = rect
        u0, v0 = -(-u0 // s) * s, -(-v0 // s) * s            # stay on the stride lattice
        d = frame.depth[v0:v1:s, u0:u1:s]
        # NaN compares false: missing pixels drop out here
        valid = (d >= np.float32(zlo)) & (d <= np.float32(zhi))
        if d.shape == frame.depth.shape:
            idx = np.flatnonzero(valid)
        else:
            full = np.zeros(frame.depth.shape, dtype=bool)
            full[v0:v1:s, u0:u1:s] = valid
            idx = np.flatnonzero(full)
        z = frame.depth.ravel().take(idx)
        rays = self._rays(K, frame.pose)
        t = frame.pose[:3, 3].astype(np.float32)
        xyz = np.empty((3, len(idx)), np.float32)
        for a in range(3):
            np.multiply(rays[a].take(idx), z, out=xyz[a])
            xyz[a] += t[a]
        n_valid = len(idx)
        if lo is not None and hi is not None:
            lo32, hi32 = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
            inside = ((xyz[0] >= lo32[0]) & (xyz[0] <= hi32[0]) & (xyz[1] >= lo32[1])
                      & (xyz[1] <= hi32[1]) & (xyz[2] >= lo32[2]) & (xyz[2] <= hi32[2]))
            xyz = np.compress(inside, xyz, axis=1)      # stays C-contiguous
        return Cloud(xyz, int(d.size), n_valid, (u0, u1, v0, v1))
