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
"""

from __future__ import annotations

import numpy as np

from wbc.robot.capsules import ClosestPair, segment_point_distances

PER = ("link", "capsule", "link_cluster")


def closest_pairs(links: list[str], frame_ids: np.ndarray, A: np.ndarray, B: np.ndarray,
                  radius: np.ndarray, points: np.ndarray, labels: np.ndarray | None = None,
                  per: str = "link", max_distance: float = np.inf,
                  d: np.ndarray | None = None, t: np.ndarray | None = None
                  ) -> list[ClosestPair]:
    """Closest pairs between capsules ``(A, B, radius)`` (C, world, m) named
    ``links`` on pinocchio frames ``frame_ids``, and ``points`` (N, 3) (m, world).

    ``labels`` (N,) cluster of each point (needed for ``per="link_cluster"``).
    ``d``, ``t`` (C, N): precomputed :func:`segment_point_distances` (the self
    filter has them), else computed here.
    """
    if per not in PER:
        raise ValueError(f"per must be one of {PER}, got {per!r}")
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    C = len(links)
    if len(P) == 0 or C == 0:
        return []
    if d is None or t is None:
        d, t = segment_point_distances(A, B, radius, P)
    names = list(dict.fromkeys(links))
    cap_link = np.array([names.index(n) for n in links])
    if per == "link_cluster":
        if labels is None:
            raise ValueError("per='link_cluster' needs the cluster labels")
        groups = [np.flatnonzero(labels == k) for k in np.unique(labels)]
    else:
        groups = [np.arange(len(P))]
    cand: list[tuple[float, int, int]] = []          # (L, capsule, point)
    for g in groups:
        dg = d[:, g]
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
        p_obj = P[i]
        axis_pt = A[c] + t[c, i] * (B[c] - A[c])
        v = p_obj - axis_pt
        nv = float(np.linalg.norm(v))
        u = v / nv if nv > 1e-12 else np.array([0.0, 0.0, 1.0])
        p_r = axis_pt + radius[c] * u
        out.append(ClosestPair(links[c], int(frame_ids[c]), p_r, p_obj.copy(), L, -u))
    return out


def min_distance(pairs: list[ClosestPair]) -> float:
    """The smallest ``L`` of ``pairs`` (m; +inf when there is none)."""
    return min((p.distance for p in pairs), default=float("inf"))
