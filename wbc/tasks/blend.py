"""The blend weight β of (A29), with the paper's sign slip corrected (NOTES §3).

``β = 1`` for ``L >= L_max``, ``(L - L_min)/(L_max - L_min)`` in between, ``0``
for ``L <= L_min``; ``L`` is the smallest robot-obstacle distance (m).  The
repulsion task is weighted ``1 - β`` (which equals the speed profile ``h(L)``
of (A19)), the posture task ``β``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from wbc.robot.capsules import ClosestPair


def beta(distance: float, L_min: float, L_max: float) -> float:
    """(A29) corrected: continuous, 0 at ``L_min`` and below, 1 at ``L_max`` and above."""
    if not L_max > L_min:
        raise ValueError(f"need L_max > L_min, got L_min={L_min}, L_max={L_max}")
    if not math.isfinite(distance):
        return 1.0
    b = (distance - L_min) / (L_max - L_min)
    return 0.0 if b < 0.0 else (1.0 if b > 1.0 else float(b))


def beta_from_pairs(pairs: Sequence[ClosestPair], L_min: float, L_max: float) -> float:
    """β from the nearest of the closest pairs (1 when there is no obstacle)."""
    if not pairs:
        return 1.0
    return beta(min(p.distance for p in pairs), L_min, L_max)
