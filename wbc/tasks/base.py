"""The task abstraction: a desired joint-velocity relation ``J q' = b``.

Convention (the paper's): a task has an error ``e(q)`` = target - current, and a
task Jacobian ``J`` with ``d(current)/dt = J q'``, so ``de/dq = -J`` for a fixed
target.  Its QP rows ask ``J q' = v_ff + K e``: the feed-forward velocity of the
target plus a proportional correction (the pattern of (A17), (A19), (A23)).
With the rows solved exactly, ``e' = -K e``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from wbc.robot.capsules import ClosestPair
from wbc.robot.model import RobotModel


@dataclass
class TickContext:
    """What tasks may read this tick besides the robot model.

    ``pairs``: closest robot-obstacle pairs (world frame, m); ``beta`` the blend
    weight of (A29); ``higher_jacobian``: the stacked task Jacobians of the
    levels above the task's level (for null-space reasoning such as the
    repulsion task's rank test, (A20-A21)); ``dt`` the control period (s).
    """

    dt: float
    pairs: list[ClosestPair] = field(default_factory=list)
    beta: float = 1.0
    higher_jacobian: np.ndarray | None = None
    #: the configuration the command is integrated from (None: the measured joints)
    q_ref: np.ndarray | None = None
    #: relative singular-value threshold of :meth:`higher_null_space`
    rank_tol: float = 1e-9
    _null: np.ndarray | None = field(default=None, repr=False)
    #: ``(U, s, Vt)`` of ``higher_jacobian``, once :meth:`higher_null_space` ran
    svd: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def set_higher(self, J: np.ndarray | None) -> None:
        """Set the stacked Jacobian of the levels above (drops the cached null space)."""
        self.higher_jacobian = J
        self._null = None
        self.svd = None

    def higher_null_space(self) -> np.ndarray:
        """Orthonormal basis (nv, k) of the null space of ``higher_jacobian``
        (computed once per level and cached)."""
        if self._null is None:
            from wbc.qp.hierarchy import _svd

            J = self.higher_jacobian
            if J is None or J.shape[0] == 0:
                raise ValueError("no levels above: the null space is the whole space")
            self.svd = _svd(J)
            s = self.svd[1]
            rank = int(np.sum(s > self.rank_tol * s[0])) if len(s) and s[0] > 0 else 0
            self._null = self.svd[2][rank:].T
        return self._null


class Task(ABC):
    """Base class of a task: ``compute_error``, ``compute_jacobian``, ``compute_rows``."""

    name: str = "task"
    #: per-row cost weights multiplying the task's weight, or None (all 1)
    row_weight: np.ndarray | None = None
    #: ``J^T J`` for a task whose Jacobian is constant (saves a product per tick)
    gram: np.ndarray | None = None

    @abstractmethod
    def compute_error(self, robot: RobotModel, ctx: TickContext) -> np.ndarray:
        """Task error ``e`` (target - current), shape (m,)."""

    @abstractmethod
    def compute_jacobian(self, robot: RobotModel, ctx: TickContext) -> np.ndarray:
        """Task Jacobian ``J`` (m, nv): ``d(current)/dt = J q'``."""

    def compute_rows(self, robot: RobotModel, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        """QP rows ``(J, b)`` of the desired relation ``J q' = b``."""
        return self.compute_jacobian(robot, ctx), self.compute_error(robot, ctx)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"
