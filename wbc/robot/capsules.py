"""The simplified collision model: capsules in link frames.

The paper (A.3, ref. [5]) measures the robot-obstacle distance ``L`` against a
simplified 3-D model of the robot.  Ours is a set of capsules (segment + radius)
attached to links.  Given obstacle points (world frame, m), :meth:`closest_pairs`
returns, vectorised over thousands of points, the closest pair
``(p_r, p_obj)`` and ``L = |p_r - p_obj|`` for each link (or each capsule):
``p_r`` lies on the capsule surface, and ``L`` is negative when a point is
inside a capsule (penetration depth).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

log = logging.getLogger("wbc.robot.capsules")

if TYPE_CHECKING:
    import pinocchio as pin

    from wbc.config.robot import Capsule


@dataclass(frozen=True)
class ClosestPair:
    """Closest robot-obstacle pair of one link (world frame, m).

    ``p_robot`` is on the capsule surface of link ``link`` (pinocchio frame
    ``frame_id``), ``p_obstacle`` is the obstacle point, ``distance`` is
    ``L = |p_r - p_obj|`` (negative inside the capsule), and ``normal`` the unit
    vector from the obstacle to the robot, ``n = (p_r - p_obj)/L`` of (A19).
    """

    link: str
    frame_id: int
    p_robot: np.ndarray
    p_obstacle: np.ndarray
    distance: float
    normal: np.ndarray


class CapsuleLike(Protocol):
    """A capsule's ends ``a``, ``b`` (link frame, m) and ``radius`` (m): the robot
    description's :class:`~wbc.config.robot.Capsule` or a perception ``CapsuleSpec``."""

    a: Sequence[float]
    b: Sequence[float]
    radius: float


def flatten_capsules(model: pin.Model, links: Mapping[str, Sequence[CapsuleLike]]
                     ) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``{link: [capsule, ...]}`` as one row per capsule: ``(links, frame ids (C,),
    a (C, 3), b (C, 3), radius (C,))``, the ends in the link frame (m).  The link
    names must be frames of ``model`` (checked by the caller, who knows the field)."""
    names, fids, a, b, r = [], [], [], [], []
    for link, caps in links.items():
        fid = model.getFrameId(link)
        for c in caps:
            names.append(link)
            fids.append(fid)
            a.append(c.a)
            b.append(c.b)
            r.append(c.radius)
    return (names, np.array(fids, dtype=int), np.array(a, float).reshape(-1, 3),
            np.array(b, float).reshape(-1, 3), np.array(r, float))


class CapsuleModel:
    """Capsules attached to robot links; placed in the world from the frame
    placements of a pinocchio ``data`` (the robot model's, updated every tick)."""

    def __init__(self, data: pin.Data, links: list[str], frame_ids: np.ndarray,
                 a_local: np.ndarray, b_local: np.ndarray, radius: np.ndarray) -> None:
        self.data = data              # pinocchio data whose oMf place the capsules
        self.links = links            # link name of each capsule
        self.frame_ids = frame_ids    # (C,) pinocchio frame of each capsule
        #: obstacle points with a non-finite coordinate dropped by the last closest_pairs
        self.dropped_points = 0
        self.a_local = a_local        # (C, 3) in the link frame
        self.b_local = b_local
        self.radius = radius          # (C,)
        self.link_names = list(dict.fromkeys(links))
        self.capsule_link = np.array([self.link_names.index(n) for n in links], dtype=int)
        # capsules sorted by link, for per-link reductions
        self._order = np.argsort(self.capsule_link, kind="stable")
        counts = np.bincount(self.capsule_link, minlength=len(self.link_names))
        self._starts = np.r_[0, np.cumsum(counts)[:-1]]
        self._fids = [int(f) for f in frame_ids]

    @classmethod
    def from_config(cls, model: pin.Model, data: pin.Data,
                    links: Mapping[str, Sequence[Capsule]]) -> CapsuleModel:
        """Capsules (link frame, m) per link name of ``model``, placed by ``data``."""
        return cls(data, *flatten_capsules(model, links))

    def __len__(self) -> int:
        return len(self.links)

    def world_segments(self) -> tuple[np.ndarray, np.ndarray]:
        """World endpoints ``(A, B)``, each (C, 3), at the last ``robot.update``."""
        oMf = self.data.oMf
        C = len(self)
        R = np.empty((C, 3, 3))
        t = np.empty((C, 3))
        for i, fid in enumerate(self._fids):
            M = oMf[fid]
            R[i] = M.rotation
            t[i] = M.translation
        A = np.einsum("cij,cj->ci", R, self.a_local) + t
        B = np.einsum("cij,cj->ci", R, self.b_local) + t
        return A, B

    def distances(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (C, N) from every capsule surface to every point, and
        the closest segment parameters ``t`` (C, N) in [0, 1]."""
        A, B = self.world_segments()
        return segment_point_distances(A, B, self.radius, points)

    def closest_pairs(self, points: np.ndarray, per: str = "link",
                      max_distance: float = np.inf) -> list[ClosestPair]:
        """Closest pair per link (``per="link"``) or per capsule (``"capsule"``).

        Only pairs with ``L < max_distance`` are returned, nearest first.
        ``points`` is (N, 3) in the world frame (m); N = 0 gives no pair.
        Points with a non-finite coordinate (a depth camera's no-return pixels)
        are dropped, counted in :attr:`dropped_points` and logged
        (:func:`finite_points`); the finite ones give the pairs.
        """
        pts, self.dropped_points = finite_points(np.asarray(points, dtype=float).reshape(-1, 3))
        if len(pts) == 0 or len(self) == 0:
            return []
        A, B = self.world_segments()
        d, t = segment_point_distances(A, B, self.radius, pts)
        j = np.argmin(d, axis=1)                       # nearest point per capsule
        dc = d[np.arange(len(self)), j]
        if per == "link":
            # per link, the capsule with the smallest distance
            o = self._order
            dmin = np.minimum.reduceat(dc[o], self._starts)
            is_min = dc[o] <= np.repeat(dmin, np.diff(np.r_[self._starts, len(o)]))
            first = np.minimum.reduceat(np.where(is_min, np.arange(len(o)), len(o)), self._starts)
            cand = o[first]
        elif per == "capsule":
            cand = np.arange(len(self))
        else:
            raise ValueError(f"per must be 'link' or 'capsule', got {per!r}")
        cand = cand[dc[cand] < max_distance]
        cand = cand[np.argsort(dc[cand])]
        out = []
        for c in cand:
            p_obj = pts[j[c]]
            axis_pt = A[c] + t[c, j[c]] * (B[c] - A[c])
            v = p_obj - axis_pt
            nv = np.linalg.norm(v)
            u = v / nv if nv > 1e-12 else np.array([0.0, 0.0, 1.0])
            p_r = axis_pt + self.radius[c] * u
            out.append(ClosestPair(self.links[c], int(self.frame_ids[c]), p_r, p_obj.copy(),
                                   float(dc[c]), -u))
        return out


_warned_nonfinite = False


def finite_points(P: np.ndarray) -> tuple[np.ndarray, int]:
    """The rows of ``P`` (N, 3; m) whose coordinates are all finite, and how
    many were dropped.

    Obstacle points are sensor data: a depth camera's no-return pixels come
    as NaN or inf, and one of them among good points used to break the
    nearest-point search (an ``IndexError``).  They are dropped, not an error
    (the rest of the cloud is still the obstacle); a warning is logged the
    first time in a process, then at debug level (every frame may have some)."""
    global _warned_nonfinite
    if P.size == 0 or np.isfinite(P.sum(axis=1)).all():   # (the common case: no copy)
        return P, 0
    good = np.isfinite(P).all(axis=1)
    n = int(len(P) - good.sum())
    log.log(logging.DEBUG if _warned_nonfinite else logging.WARNING,
            "closest pairs: dropped %d of %d obstacle points with a non-finite coordinate "
            "(no-return pixels)", n, len(P))
    _warned_nonfinite = True
    return P[good], n


def segment_point_distances(A: np.ndarray, B: np.ndarray, radius: np.ndarray,
                            P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed surface distances (C, N) (m) of N points ``P`` (N, 3) to C capsules
    ``(A, B, radius)``, and the closest segment parameters ``t`` (C, N) in [0, 1].

    Vectorised one coordinate at a time on (C, N) arrays (no (C, N, 3)
    temporaries): a few times faster than the broadcast form for thousands of
    points (the perception engineer's measurement).
    """
    P = np.asarray(P, dtype=float)
    AB = B - A
    denom = np.einsum("ij,ij->i", AB, AB)
    inv = np.where(denom > 1e-18, 1.0 / np.where(denom > 1e-18, denom, 1.0), 0.0)[:, None]
    ap = [P[:, k][None, :] - A[:, k][:, None] for k in range(3)]
    t = ap[0] * AB[:, 0:1]
    t += ap[1] * AB[:, 1:2]
    t += ap[2] * AB[:, 2:3]
    t *= inv
    np.clip(t, 0.0, 1.0, out=t)
    d2 = np.zeros_like(t)
    for k in range(3):
        e = ap[k]
        e -= t * AB[:, k:k + 1]
        e *= e
        d2 += e
    d = np.sqrt(d2, out=d2)
    d -= radius[:, None]
    return d, t


def segment_segment_closest(P0: np.ndarray, P1: np.ndarray, Q0: np.ndarray, Q1: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of K pairs of segments ``P0-P1`` and ``Q0-Q1`` (each (K, 3), m):
    returns ``(p, q)``, each (K, 3), with ``|p - q|`` the segments' distance.

    The clamped closed form (Ericson, *Real-Time Collision Detection*, 5.1.9),
    vectorised over the pairs; degenerate (point) segments and parallel ones
    are handled (a parallel pair takes the closest point of ``P0``'s
    projection, clamped).
    """
    d1 = P1 - P0
    d2 = Q1 - Q0
    r = P0 - Q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    tiny = 1e-18
    p_pt, q_pt = a <= tiny, e <= tiny
    sa = np.where(p_pt, 1.0, a)
    se = np.where(q_pt, 1.0, e)
    denom = a * e - b * b
    general = ~p_pt & ~q_pt
    # both segments: s for the infinite lines (0 when parallel), then t for that s
    s = np.where(general & (denom > tiny * np.maximum(a * e, tiny)),
                 np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / se
    # t outside [0, 1]: clamp it and recompute s for the clamped t
    s = np.where(general & (t < 0.0), np.clip(-c / sa, 0.0, 1.0), s)
    s = np.where(general & (t > 1.0), np.clip((b - c) / sa, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # a point segment: the other's closest point to it
    s = np.where(q_pt & ~p_pt, np.clip(-c / sa, 0.0, 1.0), s)
    t = np.where(q_pt, 0.0, t)
    t = np.where(p_pt & ~q_pt, np.clip(f / se, 0.0, 1.0), t)
    s = np.where(p_pt, 0.0, s)
    return P0 + s[:, None] * d1, Q0 + t[:, None] * d2
