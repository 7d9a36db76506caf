"""Stage 5b: the hidden side of each obstacle cluster, from one view (docs/perception.md).

One depth camera sees the side of an obstacle that faces it.  When the
obstacle sits between the camera and the arm, the side facing the arm is hidden
and ``L`` measured to the visible points is too large by up to the obstacle's
depth along the view rays (the scenario's forearm: +4 to +8 cm).  Everything
hidden lies *behind* the visible surface along the camera's rays, so each
cluster is completed by a simple solid fitted to what is seen, from the camera
position, on the cluster's **pixels** (:func:`cluster_pixels`: the cloud points
in its voxels, plus those of neighbouring cells too sparse for a voxel, which
are the silhouette's edge seen at a grazing angle; at most ``max_points`` of
them, evenly strided):

- **silhouette**: the pixels projected onto the image plane through their
  centroid (perspective), the principal axes of their 2-D spread, the extents
  across and along the major axis;
- **capsule** when the silhouette is elongated (``length >= elongation *
  width``): radius from the spread across the band (a band of uniform pixels:
  ``var = r^2 / 3``, over the body, without the round ends); axis direction the
  3-D principal axis of the body's pixels (without the ends: the end cap seen
  end-on at the camera's end, hidden at the other, would tilt it by ~6 degrees);
  the axis lies behind the pixels, on the line from their centroid away from the
  camera (perpendicular to the axis), at the offset ``k`` in ``[0, 1.5 r]`` that
  puts them closest to the surface (``mean (|dist to axis| - r)^2``, a 1-D
  search); the segment spans the pixels' extent along the axis;
- **sphere** otherwise: radius from the spread of the disc (``var = r^2 / 4``
  per axis), centre on the view ray through the centroid, ``k`` in ``[0, 2 r]``
  behind it, same criterion.

The solid is a :class:`Shape` (a capsule; a sphere is a capsule with ``a = b``)
whose distance to the robot's capsules is exact (:func:`segment_segment`).  The
distance stage takes, per link, the smaller of the distances to the visible
points and to the solid, so completion can only lower ``L``, never raise it
above what was seen.  ``pad`` (m, config) is added to every radius.  A cluster
wider than ``2 radius_max`` (a wall, a table, a torso) is not a capsule: it
keeps its visible points only (``kind="none"``).

Measured on the obstacle experiment's frames (scenario forearm, partner 1,
320x240, ``L`` < 0.30 m), ``L - L_true``: visible points alone +4.4 to +8.2 cm
(mean +5.9); points extended along the rays by a fixed 9 cm 0 to +4.7 cm; by
the silhouette's width -1.0 to +3.7 cm; this fit (``pad`` 0) -0.7 to +1.3 cm,
mean +0.3, s.d. 0.5 cm (radius 4.1-4.5 cm for 4.5).  Balls of 4-6 cm between
the camera and the elbow: within 0.5 cm (radius within 2 mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("none", "sphere", "capsule")


@dataclass(frozen=True)
class Shape:
    """A fitted obstacle solid: the capsule ``a``-``b`` (m, world; ``a == b``: a
    sphere) with ``radius`` (m), of cluster ``label``; ``kind`` in :data:`KINDS`."""

    label: int
    kind: str
    a: np.ndarray
    b: np.ndarray
    radius: float


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (np.cross costs ~20 us on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _image_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to the unit vector ``d`` and each other."""
    ref = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = _cross(d, ref)
    e1 /= np.sqrt(e1 @ e1)
    return e1, _cross(d, e1)


_NEIGHBOURS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                        if (i, j, k) != (0, 0, 0)], dtype=np.int64)


def cluster_pixels(xyz: np.ndarray, ijk: np.ndarray, labels: np.ndarray, size: float,
                   n_clusters: int, min_points: int = 2) -> list[np.ndarray]:
    """The cloud points (pixels) behind each cluster.

    ``xyz`` (3, N): the frame's points (m, world); ``ijk`` (M, 3): the clusters'
    voxels on the lattice of edge ``size`` (m); ``labels`` (M,): their cluster.
    A cluster also gets the pixels of its neighbouring cells that hold fewer
    than ``min_points`` pixels (the voxel stage's threshold: cells it dropped as
    too sparse, not the robot's or another object's voxels): those are the
    pixels at its silhouette's edge, seen at a grazing angle, and without them
    the silhouette comes out narrow.  Returns one (n_k, 3) array per cluster
    ``0..n_clusters-1``; a dense lookup over the clusters' voxel box, O(N).
    """
    out = [np.zeros((0, 3)) for _ in range(n_clusters)]
    if len(ijk) == 0 or xyz.shape[1] == 0:
        return out
    lo, hi = ijk.min(axis=0) - 1, ijk.max(axis=0) + 1
    dims = hi - lo + 1
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    ncell = int(np.prod(dims))
    own = (ijk - lo) @ strides
    # the pixels in the box, with their cell
    lo_m = (lo * size).astype(np.float32)
    hi_m = ((hi + 1) * size).astype(np.float32)
    idx = np.flatnonzero((xyz[0] >= lo_m[0]) & (xyz[0] < hi_m[0]))
    for a in (1, 2):                      # narrow down axis by axis
        c = xyz[a].take(idx)
        idx = idx[(c >= lo_m[a]) & (c < hi_m[a])]
    pts = xyz[:, idx]
    I = np.floor(pts / np.float32(size)).astype(np.int64).T - lo
    ok = np.all((I >= 0) & (I < dims), axis=1)     # float rounding at the box's faces
    key = I[ok] @ strides
    pts = pts[:, ok]
    # neighbours first, then the clusters' own cells over them
    lut = np.full(ncell, -1, dtype=np.int64)
    lut[(own[:, None] + (_NEIGHBOURS @ strides)[None, :]).ravel()] = np.repeat(labels, 26)
    sparse = np.bincount(key, minlength=ncell) < min_points
    lut[~sparse] = -1
    lut[own] = labels
    lab = lut[key]
    pts = pts.T
    return [pts[lab == k].astype(float) for k in range(n_clusters)]


def silhouette(points: np.ndarray, camera: np.ndarray
               ) -> tuple[float, float, float, float]:
    """The silhouette of a cluster's pixels ``points`` (n, 3) (m, world) seen
    from ``camera`` (m): the points projected onto the image plane through
    their centroid (perspective, at the centroid's depth).  Returns ``(width,
    length, var_minor, var_major)``: the extents (m) across and along the major
    axis, and the variances (m^2) across (over the body only, without its
    ends, when the silhouette is elongated) and along it."""
    m = points.mean(axis=0)
    d = m - camera
    depth = float(np.sqrt(d @ d))
    d /= depth
    e1, e2 = _image_basis(d)
    rel = points - camera
    X = rel @ np.stack([e1, e2, d], axis=1)
    X = X[:, :2] * (depth / X[:, 2])[:, None]
    X -= X.mean(axis=0)
    cxx, cyy, cxy = X[:, 0] @ X[:, 0], X[:, 1] @ X[:, 1], X[:, 0] @ X[:, 1]
    n = len(X)
    # principal axes of the 2x2 covariance, in closed form
    half = 0.5 * (cxx + cyy)
    root = float(np.hypot(0.5 * (cxx - cyy), cxy))
    lam_minor, lam_major = (half - root) / n, (half + root) / n
    ang = 0.5 * np.arctan2(2.0 * cxy, cxx - cyy)            # the major axis
    ca, sa = np.cos(ang), np.sin(ang)
    major = X[:, 0] * ca + X[:, 1] * sa
    minor = X[:, 1] * ca - X[:, 0] * sa
    width, length = float(np.ptp(minor)), float(np.ptp(major))
    var_minor = float(lam_minor)
    if length > 2.0 * width:
        # across the body only: the round ends are narrower than the band
        h = 0.5 * width
        body = (major > major.min() + h) & (major < major.max() - h)
        if body.sum() >= 3:
            var_minor = float(np.var(minor[body]))
    return width, length, var_minor, float(lam_major)


def _best_offset(Q: np.ndarray, direction: np.ndarray, r: float, k_max: float,
                 n: int = 13, refine: int = 9) -> float:
    """The offset ``k`` in ``[0, k_max]`` minimising ``mean (|Q - k d| - r)^2``:
    a grid of ``n``, then ``refine`` steps around the best (resolution
    ``k_max / ((n - 1) (refine - 1) / 2)``, 0.6 mm for the forearm).  With
    ``a = Q.d`` and ``rho^2 = |Q|^2 - a^2``, ``|Q - k d| = sqrt((a - k)^2 + rho^2)``."""
    a = Q @ direction
    rho2 = np.maximum(np.einsum("ij,ij->i", Q, Q) - a * a, 0.0)

    def best(ks: np.ndarray) -> float:
        D = np.sqrt((a[None, :] - ks[:, None]) ** 2 + rho2[None, :]) - r
        return float(ks[int(np.argmin(np.einsum("ij,ij->i", D, D)))])

    step = k_max / (n - 1)
    k = best(np.linspace(0.0, k_max, n))
    return best(np.clip(np.linspace(k - step, k + step, refine), 0.0, k_max))


def fit_shape(points: np.ndarray, camera: np.ndarray, label: int = 0, *,
              elongation: float = 1.3, radius_max: float = 0.15, min_points: int = 8,
              pad: float = 0.0, max_points: int = 300) -> Shape:
    """The solid behind a cluster whose pixels (visible surface points) are
    ``points`` (n, 3) (m, world), seen from ``camera`` (m, world): see the module
    docstring.  ``pad`` (m) is added to the fitted radius; the fit uses at most
    ``max_points`` of the points (evenly strided), the segment's ends all."""
    P_all = np.asarray(points, float).reshape(-1, 3)
    cam = np.asarray(camera, float)
    m = P_all.mean(axis=0) if len(P_all) else np.zeros(3)
    none = Shape(label, "none", m, m, 0.0)
    if len(P_all) < min_points:
        return none
    # the fit on at most max_points of them (evenly strided); the ends on all
    P = P_all[::-(-len(P_all) // max_points)] if len(P_all) > max_points else P_all
    m = P.mean(axis=0)
    width, length, var_minor, var_major = silhouette(P, cam)
    X = P - m
    if length >= elongation * width:
        # a band of uniform pixels across the silhouette: var = r^2 / 3
        r = float(np.sqrt(3.0 * var_minor))
        if r > radius_max:
            return none
        _, V = np.linalg.eigh(X.T @ X)
        a = V[:, 2]
        s = X @ a
        # the body, without the end caps (within r of either end): the caps, seen
        # end-on at the camera's end and hidden at the other, would tilt the axis
        body = (s > s.min() + r) & (s < s.max() - r)
        if body.sum() >= max(min_points, 6):
            mb = P[body].mean(axis=0)
            Xb = P[body] - mb
            _, V = np.linalg.eigh(Xb.T @ Xb)
            a = V[:, 2] * (1.0 if V[:, 2] @ a >= 0 else -1.0)
        else:
            mb, Xb = m, X
        away = mb - cam
        away -= (away @ a) * a
        na = float(np.linalg.norm(away))
        if na > 1e-9:                 # else: looking along the axis, a sphere will do
            away /= na
            sb = Xb @ a
            k = _best_offset(Xb - np.outer(sb, a), away, r, 1.5 * r)
            x0 = mb + k * away
            s = (P_all - x0) @ a
            return Shape(label, "capsule", x0 + s.min() * a, x0 + s.max() * a, r + pad)
    # a uniform disc of pixels: var = r^2 / 4 along each axis
    r = float(np.sqrt(2.0 * (var_minor + var_major)))
    if r > radius_max:
        return none
    d = m - cam
    d /= np.linalg.norm(d)
    c = m + _best_offset(X, d, r, 2.0 * r) * d
    return Shape(label, "sphere", c, c.copy(), r + pad)


def segment_segment(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of segments ``A_i B_i`` (I, 3) and ``C_k D_k`` (K, 3): the
    parameters ``s`` (I, K) on ``AB`` and ``t`` (I, K) on ``CD``, in [0, 1]
    (Ericson, Real-Time Collision Detection, 5.1.9; degenerate segments are points)."""
    d1 = (B - A)[:, None, :]
    d2 = (D - C)[None, :, :]
    r = A[:, None, :] - C[None, :, :]
    a = np.sum(d1 * d1, axis=2)
    e = np.sum(d2 * d2, axis=2)
    f = np.sum(d2 * r, axis=2)
    c = np.sum(d1 * r, axis=2)
    b = np.sum(d1 * d2, axis=2)
    eps = 1e-12
    a_ok, e_ok = a > eps, e > eps
    a_s = np.where(a_ok, a, 1.0)
    e_s = np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    s = np.where(denom > eps, np.clip((b * f - c * e) / np.where(denom > eps, denom, 1.0),
                                      0.0, 1.0), 0.0)
    s = np.where(a_ok, np.where(e_ok, s, np.clip(-c / a_s, 0.0, 1.0)), 0.0)
    t = np.where(e_ok, (b * s + f) / e_s, 0.0)
    # t outside [0, 1]: clamp it and recompute s
    lo, hi = t < 0.0, t > 1.0
    t = np.clip(t, 0.0, 1.0)
    s = np.where(lo & a_ok, np.clip(-c / a_s, 0.0, 1.0), s)
    s = np.where(hi & a_ok, np.clip((b - c) / a_s, 0.0, 1.0), s)
    return s, t


def shape_distances(A: np.ndarray, B: np.ndarray, radius: np.ndarray, shapes: list[Shape]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface distances (C, K) (m, negative when overlapping) between C robot
    capsules ``(A, B, radius)`` and the K ``shapes``, and the closest points on
    the capsules' axes (C, K, 3) and on the shapes' axes (C, K, 3)."""
    Sa = np.array([s.a for s in shapes], float).reshape(-1, 3)
    Sb = np.array([s.b for s in shapes], float).reshape(-1, 3)
    Sr = np.array([s.radius for s in shapes], float)
    s, t = segment_segment(A, B, Sa, Sb)
    P = A[:, None, :] + s[:, :, None] * (B - A)[:, None, :]
    Q = Sa[None, :, :] + t[:, :, None] * (Sb - Sa)[None, :, :]
    d = np.linalg.norm(P - Q, axis=2) - radius[:, None] - Sr[None, :]
    return d, P, Q
