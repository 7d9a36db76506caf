"""The force DMP (A11-A13): the squeeze-force profile of the "Carry" stage.

Same transformation system as the motion DMPs, on the force signal ``f`` [N]::

    tau * df1/dt = f2                                                (A12)
    tau * df2/dt = M (f~_g - f1) - N f2 + h(s; beta)                 (A11)
    h(s; beta)   = sum_i(phi_i beta_i) / sum_i(phi_i) * (f_g - f0) * s  (A13)

with its own gains (paper: ``N = 25``, ``M = N^2/4``), the goal ``f_g = f(T)`` and its
own moving goal ``f~_g`` (the paper writes ``\\bar f_g``, from ``f0`` to ``f_g`` as in
(A8)).  It is driven by the *same* phase ``s`` as the motion DMPs of its stage: a
:class:`~wbc.learning.stepper.PhaseStepper` holding both advances them together, through
pauses too, so motion and force cannot drift apart.

The squeeze force of a carried box usually starts and ends near the same value, so
``f_g - f0`` is often close to 0: the guard of :class:`~wbc.learning.dmp.DMP` then
gives the force DMP a fixed amplitude (its demonstrated range), and a new force goal
(a heavier box) moves the attractor smoothly through the moving goal instead of
rescaling a vanishing ``f_g - f0``.  Set ``force_start`` too to shift the whole
profile.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

from wbc.config.learning import (
    ALPHA_GOAL,
    ALPHA_PHASE,
    AMPLITUDE_TOL,
    DEFAULT_N,
    Approximator,
    GoalResponse,
)
from wbc.learning.dmp import DMP

__all__ = ["DEFAULT_N", "ForceDMP"]


class ForceDMP(DMP):
    """A DMP on the squeeze force [N] with the gains ``N`` (damping) and ``M`` (stiffness).

    ``M`` defaults to ``N^2 / 4`` (critical damping, A11).  ``n_dims`` is 1 unless a
    multi-axis force profile is learned (e.g. ``names=("fx", "fy", "fz")``).
    """

    kind: ClassVar[str] = "force"

    def __init__(self, *, N: float = DEFAULT_N, M: float | None = None, n_basis: int = 40,
                 alpha_phase: float = ALPHA_PHASE, alpha_goal: float = ALPHA_GOAL,
                 moving_goal: bool = True, amplitude_tol: float = AMPLITUDE_TOL,
                 overlap: float = 0.5, names: Sequence[str] = ("f",),
                 approximator: Approximator = "rbfn",
                 goal_response: GoalResponse = "min_jerk") -> None:
        super().__init__(len(names), n_basis=n_basis, D=N, K=M, alpha_phase=alpha_phase,
                         alpha_goal=alpha_goal, moving_goal=moving_goal, scaling="axis",
                         amplitude_tol=amplitude_tol, overlap=overlap, names=names,
                         approximator=approximator, goal_response=goal_response)

    @property
    def N(self) -> float:
        """Damping ``N`` of (A11)."""
        return self.D

    @property
    def M(self) -> float:
        """Stiffness ``M`` of (A11)."""
        return self.K

    def __repr__(self) -> str:
        return (f"ForceDMP(N={self.N}, M={self.M}, n_basis={self.n_basis}, "
                f"tau={self.tau:.4g} s, fitted={self.fitted})")
