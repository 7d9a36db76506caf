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


class Blend:
    """β (A29) for a stack: the thresholds and distances of named tasks.

    A source is any task with ``L_min`` and ``L_max`` (m) and a method
    ``blend_distance(robot, ctx) -> float`` (m): the repulsion task (the nearest
    robot-obstacle pair, the paper's ``L``) or the self-collision task (the
    nearest pair of links).  With several sources β is the smallest of theirs:
    the posture recovery yields to whichever is nearest its own thresholds.
    """

    def __init__(self, sources: Sequence[object]) -> None:
        if not sources:
            raise ValueError("a blend needs at least one task to read its thresholds from")
        for t in sources:
            if not can_blend(t):
                raise ValueError(f"task {getattr(t, 'name', t)!r} gives no β: it has no "
                                 "L_min, L_max and blend_distance (a repulsion or "
                                 "self-collision task does)")
        self.sources = list(sources)

    @property
    def names(self) -> list[str]:
        return [getattr(t, "name", "?") for t in self.sources]

    def beta(self, robot: object, ctx: object) -> float:
        """β at the current state (``robot`` updated, ``ctx.pairs`` set)."""
        b = 1.0
        for t in self.sources:
            x = beta(t.blend_distance(robot, ctx), t.L_min, t.L_max)  # type: ignore[attr-defined]
            if x < b:
                b = x
        return b

    def __repr__(self) -> str:
        return f"Blend({self.names})"


def can_blend(task: object) -> bool:
    """True when ``task`` can give β its thresholds and distance (see :class:`Blend`)."""
    return all(hasattr(task, a) for a in ("L_min", "L_max", "blend_distance"))
