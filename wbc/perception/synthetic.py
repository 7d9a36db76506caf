"""Synthetic depth images of analytic scenes, for tests and benchmarks without OpenGL.

A numpy ray caster with the camera model of :mod:`wbc.interface` (pinhole,
depth along the optical axis, optical frame x right, y down, z forward; pose =
optical frame in the world).  Shapes (world frame, m): :class:`Sphere`,
:class:`Capsule`, :class:`Box` (oriented), :class:`Plane`.  The robot can be
drawn from its own capsules (:func:`robot_capsules`), shrunk a little so that
its surface lies inside the self filter's model as the real meshes do.

The rendered frames of the simulated world (:mod:`wbc.world.camera`) are the
realistic test; these images isolate one stage at a time with exact geometry.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wbc.interface import CameraIntrinsics, DepthFrame


@dataclass(frozen=True)
class Sphere:
    center: Sequence[float]
    radius: float


@dataclass(frozen=True)
class Capsule:
    a: Sequence[float]
    b: Sequence[float]
    radius: float


@dataclass(frozen=True)
class Box:
    center: Sequence[float]
    half: Sequence[float]
    R: np.ndarray | None = None


@dataclass(frozen=True)
class Plane:
    """``normal . p = offset``."""

    normal: Sequence[float]
    offset: float


Shape = Sphere | Capsule | Box | Plane


def look_at(pos: Sequence[float], target: Sequence[float],
            up: Sequence[float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """4x4 pose of an optical frame at ``pos`` looking at ``target``."""
    p = np.asarray(pos, float)
    f = np.asarray(target, float) - p
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, float))
    r /= np.linalg.norm(r)
    dn = np.cross(f, r)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = r, dn, f, p
    return T


def kinect(width: int = 320, height: int = 240, fovy_deg: float = 45.0,
           z_min: float = 0.5, z_max: float = 4.0) -> CameraIntrinsics:
    """Intrinsics as the world's camera builds them (square pixels, centred)."""
    fy = 0.5 * height / np.tan(np.radians(fovy_deg) / 2)
    return CameraIntrinsics(width, height, fy, fy, (width - 1) / 2, (height - 1) / 2,
                            z_min, z_max)


def _sphere(o: np.ndarray, d: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    oc = o - c
    a = np.einsum("ij,ij->i", d, d)
    b = 2.0 * d @ oc
    cc = oc @ oc - r * r
    disc = b * b - 4 * a * cc
    s = np.full(len(d), np.inf)
    ok = disc >= 0
    sq = np.sqrt(disc[ok])
    s1 = (-b[ok] - sq) / (2 * a[ok])
    s2 = (-b[ok] + sq) / (2 * a[ok])
    s[ok] = np.where(s1 > 1e-9, s1, np.where(s2 > 1e-9, s2, np.inf))
    return s


def _capsule(o: np.ndarray, d: np.ndarray, A: np.ndarray, B: np.ndarray, r: float) -> np.ndarray:
    s = np.minimum(_sphere(o, d, A, r), _sphere(o, d, B, r))
    ab = B - A
    L2 = ab @ ab
    if L2 < 1e-18:
        return s
    u = ab / np.sqrt(L2)
    # infinite cylinder about A + t u: |(o - A + s d) x u| = r
    w = o - A
    dp = d - np.outer(d @ u, u)
    wp = w - (w @ u) * u
    a = np.einsum("ij,ij->i", dp, dp)
    b = 2.0 * dp @ wp
    c = wp @ wp - r * r
    disc = b * b - 4 * a * c
    ok = (disc >= 0) & (a > 1e-18)
    sc = np.full(len(d), np.inf)
    sc[ok] = (-b[ok] - np.sqrt(disc[ok])) / (2 * a[ok])
    hit = ok & (sc > 1e-9)
    t = np.full(len(d), -1.0)
    t[hit] = (w @ u + sc[hit] * (d[hit] @ u)) / np.sqrt(L2)
    sc[~hit | (t < 0) | (t > 1)] = np.inf
    return np.minimum(s, sc)


def _box(o: np.ndarray, d: np.ndarray, c: np.ndarray, half: np.ndarray,
         R: np.ndarray) -> np.ndarray:
    ol = (o - c) @ R
    dl = d @ R
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dl
        t1 = (-half - ol) * inv
        t2 = (half - ol) * inv
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    s = np.where((tmax >= tmin) & (tmax > 1e-9), np.where(tmin > 1e-9, tmin, tmax), np.inf)
    return s


def _plane(o: np.ndarray, d: np.ndarray, n: np.ndarray, h: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (h - n @ o) / (d @ n)
    return np.where(s > 1e-9, s, np.inf)


def render(K: CameraIntrinsics, pose: np.ndarray, shapes: Sequence[Shape]) -> np.ndarray:
    """True depth (H, W) float32 (m along the optical axis, inf where nothing)."""
    u = np.arange(K.width)
    v = np.arange(K.height)
    uu, vv = np.meshgrid(u, v)
    dc = np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones_like(uu, float)], -1)
    R, o = pose[:3, :3], pose[:3, 3]
    d = dc.reshape(-1, 3) @ R.T        # optical z component 1: ray parameter = depth
    s = np.full(len(d), np.inf)
    for sh in shapes:
        if isinstance(sh, Sphere):
            s = np.minimum(s, _sphere(o, d, np.asarray(sh.center, float), sh.radius))
        elif isinstance(sh, Capsule):
            s = np.minimum(s, _capsule(o, d, np.asarray(sh.a, float), np.asarray(sh.b, float),
                                       sh.radius))
        elif isinstance(sh, Box):
            Rb = np.eye(3) if sh.R is None else np.asarray(sh.R, float)
            s = np.minimum(s, _box(o, d, np.asarray(sh.center, float),
                                   np.asarray(sh.half, float), Rb))
        elif isinstance(sh, Plane):
            n = np.asarray(sh.normal, float)
            s = np.minimum(s, _plane(o, d, n / np.linalg.norm(n), sh.offset))
        else:
            raise TypeError(f"unknown shape {sh!r}")
    return s.reshape(K.height, K.width).astype(np.float32)


def sensor(depth: np.ndarray, K: CameraIntrinsics, rng: np.random.Generator | None = None,
           sigma: float = 0.0, dropout: float = 0.0, speckle: float = 0.0) -> np.ndarray:
    """A sensor reading of a true depth image: NaN outside ``[z_min, z_max]``,
    Gaussian noise growing with the square of the depth (``sigma`` m at 1 m),
    ``dropout`` fraction of missing pixels, ``speckle`` fraction of pixels with a
    random depth in the valid range (phantom readings)."""
    rng = rng or np.random.default_rng(0)
    z = depth.astype(np.float64).copy()
    if sigma > 0:
        z += rng.standard_normal(z.shape) * sigma * np.where(np.isfinite(z), z, 0.0) ** 2
    if speckle > 0:
        m = rng.random(z.shape) < speckle
        z[m] = rng.uniform(K.z_min, K.z_max, int(m.sum()))
    z[(z < K.z_min) | (z > K.z_max) | ~np.isfinite(z)] = np.nan
    if dropout > 0:
        z[rng.random(z.shape) < dropout] = np.nan
    return z.astype(np.float32)


def frame(depth: np.ndarray, K: CameraIntrinsics, pose: np.ndarray, t: float = 0.0,
          seq: int = 0) -> DepthFrame:
    """Wrap a depth image as a :class:`DepthFrame`."""
    return DepthFrame(t=t, seq=seq, depth=depth, intrinsics=K, pose=pose)


def robot_capsules(A: np.ndarray, B: np.ndarray, radius: np.ndarray,
                   shrink: float = 0.005) -> list[Capsule]:
    """The robot drawn as its capsules (world, m), each ``shrink`` m thinner."""
    return [Capsule(a, b, max(r - shrink, 1e-3)) for a, b, r in zip(A, B, radius, strict=True)]
