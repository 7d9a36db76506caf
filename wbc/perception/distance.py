"""Stage 6: closest robot-obstacle pairs, (A19)'s ``L`` and ``(p_r, p_obj)`` (NOTES.md 3-4).

"``L`` is the minimum distance between the simplified robot model and the
obstacle points, with the closest pair ``(p_r, p_obj)``."  For each robot link
(collision capsule set of the robot description) near an obstacle, the nearest
obstacle point ``p_obj`` (a voxel centroid, world frame, m), the nearest point
``p_r`` on the capsule surface, ``L = |p_r - p_obj|`` (negative inside the
capsule) and the unit normal ``n = (p_r - p_obj)/L`` from the obstacle to the
robot, as :class:`wbc.robot.capsules.ClosestPair` -- the objects the repulsion
task consumes (several at once) and from whose nearest distance β is computed
(:func:`wbc.tasks.blend.beta_from_pairs`).

Granularity (``per``): one pair per link (what the ground truth
:meth:`wbc.world.world.GroundTruth.closest_pairs` gives), per capsule, or per
link *and* cluster (a link between two obstacles is pushed away from both).
Only pairs with ``L < max_distance`` are returned, nearest first.

The obstacle is its visible points and, when the shape stage fitted them, the
solids that complete each cluster's hidden side (:mod:`wbc.perception.shape`):
for a point the pair is as above; for a solid, ``p_obj`` is the nearest point
of its surface and ``L`` the exact capsule-capsule distance.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wbc.perception.shape import Shape, shape_distances
from wbc.robot.capsules import ClosestPair, finite_points, segment_point_distances

PER = ("link", "capsule", "link_cluster")


def closest_pairs(links: list[str], frame_ids: np.ndarray, A: np.ndarray, B: np.ndarray,
                  radius: np.ndarray, points: np.ndarray, labels: np.ndarray | None = None,
                  per: str = "link", max_distance: float = np.inf,
                  d: np.ndarray | None = None, t: np.ndarray | None = None,
                  shapes: Sequence[Shape] = ()) -> list[ClosestPair]:
    """Closest pairs between capsules ``(A, B, radius)`` (C, world, m) named
    ``links`` on pinocchio frames ``frame_ids``, and the obstacle: ``points``
    (N, 3) (m, world) and fitted ``shapes`` (:mod:`wbc.perception.shape`, the
    clusters' hidden sides; exact capsule-capsule distances).  Per link (or
    capsule, or link and cluster) the nearest of both is taken.

    ``labels`` (N,) cluster of each point (needed for ``per="link_cluster"``).
    ``d``, ``t`` (C, N): precomputed :func:`segment_point_distances` (the self
    filter has them), else computed here.  Without them, points with a
    non-finite coordinate (a depth camera's no-return pixels) are dropped and
    logged (:func:`wbc.robot.capsules.finite_points`); with them, the caller
    filtered the points.
    """
    if per not in PER:
        raise ValueError(f"per must be one of {PER}, got {per!r}")
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    if d is None or t is None:   # non-finite points (no-return pixels) dropped
        good, dropped = finite_points(P)
        if dropped:
            if labels is not None:
                labels = np.asarray(labels)[np.isfinite(P).all(axis=1)]
            P = good
    shapes = [s for s in shapes if s.kind != "none"]
    C = len(links)
    N = len(P)
    if (N == 0 and not shapes) or C == 0:
        return []
    if N == 0:
        d, t = np.zeros((C, 0)), np.zeros((C, 0))
    elif d is None or t is None:
        d, t = segment_point_distances(A, B, radius, P)
    if per == "link_cluster" and labels is None and N:
        raise ValueError("per='link_cluster' needs the cluster labels")
    lab = np.zeros(N, dtype=int) if labels is None else np.asarray(labels, dtype=int)
    if shapes:
        dS, PS, QS = shape_distances(A, B, radius, shapes)
        D = np.hstack([d, dS])
        lab = np.r_[lab, [s.label for s in shapes]].astype(int)
    else:
        D = d
    names = list(dict.fromkeys(links))
    cap_link = np.array([names.index(n) for n in links])
    if per == "link_cluster":
        groups = [np.flatnonzero(lab == k) for k in np.unique(lab)]
    else:
        groups = [np.arange(D.shape[1])]
    cand: list[tuple[float, int, int]] = []          # (L, capsule, element)
    for g in groups:
        dg = D[:, g]
        j = np.argmin(dg, axis=1)
        dc = dg[np.arange(C), j]
        if per == "capsule":
            best = np.arange(C)
        else:
            # per link, its capsule with the smallest distance
            best = np.array([np.flatnonzero(cap_link == k)[np.argmin(dc[cap_link == k])]
                             for k in range(len(names))])
        for c in best:
            if dc[c] < max_distance:
                cand.append((float(dc[c]), int(c), int(g[j[c]])))
    cand.sort()
    out = []
    for L, c, i in cand:
        if i < N:
            p_obj = P[i].copy()
            axis_pt = A[c] + t[c, i] * (B[c] - A[c])
            v = p_obj - axis_pt
        else:
            k = i - N
            axis_pt, q = PS[c, k], QS[c, k]
            v = q - axis_pt
        nv = float(np.linalg.norm(v))
        u = v / nv if nv > 1e-12 else np.array([0.0, 0.0, 1.0])
        if i >= N:
            p_obj = q - shapes[k].radius * u
        p_r = axis_pt + radius[c] * u
        out.append(ClosestPair(links[c], int(frame_ids[c]), p_r, p_obj, L, -u))
    return out


def min_distance(pairs: list[ClosestPair]) -> float:
    """The smallest ``L`` of ``pairs`` (m; +inf when there is none)."""
    return min((p.distance for p in pairs), default=float("inf"))
