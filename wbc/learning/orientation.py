"""Orientation as a 3-D DMP that stays on SO(3): the log map about the start.

Quaternions are **scalar-last** ``(x, y, z, w)`` (scipy's and pinocchio's XYZQUAT
order), unit norm, world frame.  An orientation path ``q(t)`` is written in the chart
about an origin ``q_o`` (the start of the movement)::

    r(t) = Log(q_o^-1 ⊗ q(t)),        q(t) = q_o ⊗ Exp(r(t))

``r`` is a rotation vector [rad] in the frame of ``q_o``.  Each of its components is
learned by an ordinary DMP (A9-A10); whatever ``r`` the DMP produces, ``Exp`` maps it
to a unit quaternion, so the path never leaves SO(3).  This replaces the paper's
"Move stage: 7 DMPs" (x, y, z plus four quaternion components learned independently,
which drifts off the unit sphere and needs renormalising) by 3 + 3 DMPs
(NOTES.md: "orientation through a representation that stays on SO(3)").  The chart
is one-to-one for rotations below pi from the origin; :func:`log` picks the short way.

Rates: ``ω_body = J_r(r) dr/dt`` with the right Jacobian of SO(3)
``J_r(r) = I - a(θ) [r]x + b(θ) [r]x²``, ``a = (1 - cos θ)/θ²``,
``b = (θ - sin θ)/θ³``; the world angular velocity is ``R(q) ω_body`` and the world
angular acceleration ``R(q) (J_r r'' + (dJ_r/dt) r')`` (``d(R ω_b)/dt = R dω_b/dt``
because ``ω_b x ω_b = 0``).  Series expansions are used below ``θ = 0.1``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

_SMALL = 0.1


# --------------------------------------------------------------------- quaternions
def normalize(q: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion(s), shape ``(..., 4)``."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def multiply(p: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product ``p ⊗ q`` (scalar-last), broadcasting over leading axes."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack([
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
        pw * qw - px * qx - py * qy - pz * qz,
    ], axis=-1)


def conjugate(q: ArrayLike) -> NDArray[np.float64]:
    """Inverse of a unit quaternion."""
    q = np.array(q, dtype=float)
    q[..., :3] *= -1.0
    return q


def make_continuous(q: ArrayLike) -> NDArray[np.float64]:
    """Flip signs along a path so that neighbours lie in one hemisphere (q ~ -q)."""
    q = np.array(q, dtype=float)
    if q.shape[0] > 1:
        dots = np.einsum("ij,ij->i", q[1:], q[:-1])
        flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
        q *= flips[:, None]
    return q


def mean(q: ArrayLike, weights: ArrayLike | None = None) -> NDArray[np.float64]:
    """Average orientation (Markley et al. 2007): top eigenvector of ``sum w q q^T``."""
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    w = np.ones(len(q)) if weights is None else np.asarray(weights, dtype=float)
    m = (q * w[:, None]).T @ q
    vals, vecs = np.linalg.eigh(m)
    out = vecs[:, -1]
    return out if out[3] >= 0.0 else -out


def to_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix (or matrices, ``(..., 3, 3)``) of unit quaternion(s)."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


# ------------------------------------------------------------------ exp and log
def exp(r: ArrayLike) -> NDArray[np.float64]:
    """``Exp``: rotation vector(s) [rad] -> unit quaternion(s) (scalar-last)."""
    r = np.asarray(r, dtype=float)
    th = np.linalg.norm(r, axis=-1)
    small = th < _SMALL
    th2 = th * th
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(small, 0.5 - th2 / 48.0 + th2 * th2 / 3840.0 - th2**3 / 645120.0,
                     np.sin(0.5 * th) / np.where(small, 1.0, th))
    return np.concatenate([r * k[..., None], np.cos(0.5 * th)[..., None]], axis=-1)


def log(q: ArrayLike) -> NDArray[np.float64]:
    """``Log``: unit quaternion(s) -> rotation vector(s) of angle <= pi."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    v = q[..., :3]
    n = np.linalg.norm(v, axis=-1)
    w = q[..., 3]
    small = n < 1e-8
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(small, 2.0 / np.where(w == 0.0, 1.0, w), 2.0 * np.arctan2(n, w) / n)
    return v * k[..., None]


def _ab(th: float) -> tuple[float, float, float, float]:
    """``a, b`` of the right Jacobian and ``a'/θ, b'/θ``."""
    if th < _SMALL:
        t2 = th * th
        a = 0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2**3 / 40320.0
        b = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2**3 / 362880.0
        da = -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0 + t2**3 / 453600.0
        db = -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0 + t2**3 / 4989600.0
        return a, b, da, db
    s, c = math.sin(th), math.cos(th)
    a = (1.0 - c) / th**2
    b = (th - s) / th**3
    da = (th * s - 2.0 * (1.0 - c)) / th**4
    db = ((1.0 - c) * th - 3.0 * (th - s)) / th**5
    return a, b, da, db


def _ab_array(th: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Vectorised :func:`_ab`."""
    small = th < _SMALL
    t2 = th * th
    tb = np.where(small, 1.0, th)
    s, c = np.sin(tb), np.cos(tb)
    a = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2**3 / 40320.0,
                 (1.0 - c) / tb**2)
    b = np.where(small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2**3 / 362880.0,
                 (tb - s) / tb**3)
    da = np.where(small, -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0 + t2**3 / 453600.0,
                  (tb * s - 2.0 * (1.0 - c)) / tb**4)
    db = np.where(small, -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0 + t2**3 / 4989600.0,
                  ((1.0 - c) * tb - 3.0 * (tb - s)) / tb**5)
    return a, b, da, db


def right_jacobian(r: ArrayLike) -> NDArray[np.float64]:
    """``J_r(r)`` (3x3) with ``ω_body = J_r(r) dr/dt`` for ``q = q_o ⊗ Exp(r)``."""
    r = np.asarray(r, dtype=float)
    a, b, _, _ = _ab(float(np.linalg.norm(r)))
    k = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    return np.eye(3) - a * k + b * (k @ k)


def body_rates(r: ArrayLike, rd: ArrayLike, rdd: ArrayLike
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Body angular velocity and acceleration from chart rates, arrays ``(n, 3)``.

    ``ω_b = J_r(r) r'`` and ``dω_b/dt = J_r(r) r'' + (dJ_r/dt) r'`` with
    ``(dJ_r/dt) r' = -a' θ' (r x r') + b' θ' r x (r x r') + b r' x (r x r')``.
    """
    r = np.atleast_2d(np.asarray(r, dtype=float))
    rd = np.atleast_2d(np.asarray(rd, dtype=float))
    rdd = np.atleast_2d(np.asarray(rdd, dtype=float))
    th = np.linalg.norm(r, axis=1)
    a, b, da, db = (c[:, None] for c in _ab_array(th))
    rxd = np.cross(r, rd)
    rxrxd = np.cross(r, rxd)
    w = rd - a * rxd + b * rxrxd
    rxdd = np.cross(r, rdd)
    jdd = rdd - a * rxdd + b * np.cross(r, rxdd)
    rdotrd = np.einsum("ij,ij->i", r, rd)[:, None]  # θ θ' ; a' θ' = (a'/θ) (r . r')
    jdot = -da * rdotrd * rxd + db * rdotrd * rxrxd + b * np.cross(rd, rxd)
    return w, jdd + jdot


def body_rates_scalar(r: list[float], rd: list[float], rdd: list[float]
                      ) -> tuple[list[float], list[float]]:
    """:func:`body_rates` for one sample in plain floats (the stage's control tick)."""
    r0, r1, r2 = r
    d0, d1, d2 = rd
    e0, e1, e2 = rdd
    a, b, da, db = _ab(math.sqrt(r0 * r0 + r1 * r1 + r2 * r2))
    # r x rd, r x (r x rd)
    c0, c1, c2 = r1 * d2 - r2 * d1, r2 * d0 - r0 * d2, r0 * d1 - r1 * d0
    cc0, cc1, cc2 = r1 * c2 - r2 * c1, r2 * c0 - r0 * c2, r0 * c1 - r1 * c0
    w = [d0 - a * c0 + b * cc0, d1 - a * c1 + b * cc1, d2 - a * c2 + b * cc2]
    f0, f1, f2 = r1 * e2 - r2 * e1, r2 * e0 - r0 * e2, r0 * e1 - r1 * e0
    ff0, ff1, ff2 = r1 * f2 - r2 * f1, r2 * f0 - r0 * f2, r0 * f1 - r1 * f0
    g0, g1, g2 = d1 * c2 - d2 * c1, d2 * c0 - d0 * c2, d0 * c1 - d1 * c0
    rr = r0 * d0 + r1 * d1 + r2 * d2
    ka, kb = -da * rr, db * rr
    wd = [e0 - a * f0 + b * ff0 + ka * c0 + kb * cc0 + b * g0,
          e1 - a * f1 + b * ff1 + ka * c1 + kb * cc1 + b * g1,
          e2 - a * f2 + b * ff2 + ka * c2 + kb * cc2 + b * g2]
    return w, wd


def exp_scalar(r: list[float]) -> tuple[float, float, float, float]:
    """:func:`exp` for one rotation vector in plain floats."""
    r0, r1, r2 = r
    th = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if th < _SMALL:
        t2 = th * th
        k = 0.5 - t2 / 48.0 + t2 * t2 / 3840.0 - t2**3 / 645120.0
    else:
        k = math.sin(0.5 * th) / th
    return r0 * k, r1 * k, r2 * k, math.cos(0.5 * th)


def rotate_scalar(q: tuple[float, float, float, float], v: list[float]) -> list[float]:
    """``R(q) v`` for one unit quaternion and vector in plain floats."""
    x, y, z, w = q
    v0, v1, v2 = v
    # t = 2 q_v x v ; v' = v + w t + q_v x t
    t0 = 2.0 * (y * v2 - z * v1)
    t1 = 2.0 * (z * v0 - x * v2)
    t2 = 2.0 * (x * v1 - y * v0)
    return [v0 + w * t0 + y * t2 - z * t1,
            v1 + w * t1 + z * t0 - x * t2,
            v2 + w * t2 + x * t1 - y * t0]


def multiply_scalar(p: tuple[float, ...], q: tuple[float, ...]
                    ) -> tuple[float, float, float, float]:
    """:func:`multiply` for one pair in plain floats."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return (pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz)


class OrientationChart:
    """The log-map chart about ``origin`` (a unit quaternion, scalar-last, world)."""

    def __init__(self, origin: ArrayLike) -> None:
        q = np.asarray(origin, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) == 0.0:
            raise ValueError(f"origin must be a quaternion (x, y, z, w), got {origin!r}")
        self.origin = normalize(q)
        self._inv = conjugate(self.origin)
        self._origin_t = tuple(float(v) for v in self.origin)

    def to_chart(self, q: ArrayLike) -> NDArray[np.float64]:
        """``r = Log(origin^-1 ⊗ q)`` [rad], shape ``(..., 3)``."""
        return log(multiply(self._inv, normalize(q)))

    def from_chart(self, r: ArrayLike) -> NDArray[np.float64]:
        """``q = origin ⊗ Exp(r)`` (unit, scalar-last, sign chosen so that ``w >= 0``)."""
        q = multiply(self.origin, exp(r))
        return np.where(q[..., 3:4] < 0.0, -q, q)

    def world_rates(self, r: ArrayLike, rd: ArrayLike, rdd: ArrayLike
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Quaternions, world angular velocity [rad/s] and acceleration [rad/s²]."""
        r = np.atleast_2d(np.asarray(r, dtype=float))
        q = self.from_chart(r)
        wb, wdb = body_rates(r, rd, rdd)
        rot = to_matrix(q)
        return q, np.einsum("nij,nj->ni", rot, wb), np.einsum("nij,nj->ni", rot, wdb)

    def world_rates_scalar(self, r: list[float], rd: list[float], rdd: list[float]
                           ) -> tuple[tuple[float, ...], list[float], list[float]]:
        """:meth:`world_rates` for one sample in plain floats."""
        q = multiply_scalar(self._origin_t, exp_scalar(r))
        if q[3] < 0.0:
            q = (-q[0], -q[1], -q[2], -q[3])
        wb, wdb = body_rates_scalar(r, rd, rdd)
        return q, rotate_scalar(q, wb), rotate_scalar(q, wdb)
