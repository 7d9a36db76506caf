"""The canonical system (A3): one phase ``s`` that drives every DMP of a stage.

``tau * ds/dt = -alpha_1 * s`` with ``s(0) = 1``, so ``s(t) = exp(-alpha_1 t / tau)``.

Time convention (explicit, because the paper's ``tau = 1`` hides it): ``tau`` is in
**seconds** and equals the nominal duration of the movement.  The paper's setting
"``tau = 1`` with time normalised by the demonstration's duration" is the same system
written in normalised time ``u = t / T``; here ``u = t / tau`` is called the
*progress* (0 at the start, 1 at the nominal end).  A new duration is a new ``tau``:
the whole motion is time-scaled, nothing else changes.

``alpha_1`` is not given in the paper.  We use ``ln(100)`` so that ``s = 0.01`` at the
nominal end (the convention of Ijspeert et al. 2013 and of movement_primitives):
the forcing term, proportional to ``s``, has then faded to 1 % and the spring-damper
takes the system home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.config.learning import ALPHA_PHASE

__all__ = ["ALPHA_PHASE", "CanonicalSystem"]


@dataclass(frozen=True)
class CanonicalSystem:
    """Phase ``s(t)`` of (A3), ``tau * ds/dt = -alpha * s``, ``s(0) = 1``.

    ``tau`` is the movement duration in seconds; ``alpha`` is ``alpha_1`` (dimensionless).
    The phase is a closed-form function of (warped) time, so it is exact at any step
    size; :class:`wbc.learning.stepper.PhaseStepper` advances it through pauses by warping
    time, never by integrating (A3) numerically.
    """

    tau: float = 1.0
    alpha: float = ALPHA_PHASE

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tau) and self.tau > 0.0):
            raise ValueError(f"tau must be a positive duration in seconds, got {self.tau!r}")
        if not (math.isfinite(self.alpha) and self.alpha > 0.0):
            raise ValueError(f"alpha must be positive, got {self.alpha!r}")

    def phase(self, t: ArrayLike) -> NDArray[np.float64]:
        """``s(t) = exp(-alpha t / tau)`` for ``t`` in seconds since the start (A3)."""
        return np.exp(-self.alpha * np.asarray(t, dtype=float) / self.tau)

    def phase_rate(self, t: ArrayLike) -> NDArray[np.float64]:
        """``ds/dt = -alpha s / tau`` [1/s] (A3)."""
        return -self.alpha / self.tau * self.phase(t)

    def time(self, s: ArrayLike) -> NDArray[np.float64]:
        """Inverse of :meth:`phase`: seconds since the start at which the phase is ``s``."""
        s = np.asarray(s, dtype=float)
        if np.any(s <= 0.0) or np.any(s > 1.0):
            raise ValueError("the phase lies in (0, 1]")
        return -self.tau * np.log(s) / self.alpha

    def progress(self, t: ArrayLike) -> NDArray[np.float64]:
        """``u = t / tau``: 0 at the start, 1 at the nominal end."""
        return np.asarray(t, dtype=float) / self.tau
