"""Gaussian basis functions of the forcing term (A4-A5).

``phi_i(s) = exp(-d_i (s - c_i)^2)``; the forcing term uses the normalised mixture
``sum_i phi_i w_i / sum_i phi_i``.  Centres are spaced evenly in *time* over the
nominal duration, ``c_i = exp(-alpha_1 u_i)`` with ``u_i = i / (N - 1)``, as NOTES.md
asks (evenly spaced in ``s`` would crowd them at the start of the movement).  Widths
come from the spacing: neighbouring Gaussians cross at ``overlap`` (0.5 by default),
``d_i = ln(1/overlap) / ((c_{i+1} - c_i) / 2)^2``; the last one reuses its
neighbour's spacing.

Two function approximators share the basis (``approximator``, as dmpbbo's
``FunctionApproximatorRBFN`` and ``FunctionApproximatorLWR``):

* ``"rbfn"`` (the paper's (A4)): a weight per basis function, ``m(s) = sum_i psi_i w_i``;
* ``"lwr"``: a local line per basis function (locally weighted regression, Atkeson
  and Schaal), ``m(s) = sum_i psi_i (w_i + v_i (s - c_i))``: twice the parameters,
  and a curved forcing term needs fewer basis functions.

Both are linear in their parameters: :meth:`GaussianBasis.features` is the design
row (``N`` or ``2 N`` columns) every fit of :mod:`wbc.learning.dmp` solves over.

The normalised mixture is evaluated as a softmax of ``-d_i (s - c_i)^2`` (shifting by
the largest exponent), so it never divides 0 by 0 far from the centres, e.g. after the
nominal end when ``s`` keeps decaying towards 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.config.learning import ALPHA_PHASE, MAX_ALPHA_PHASE, MAX_BASIS, Approximator


class GaussianBasis:
    """``n_basis`` Gaussians in the phase, centred evenly in time (A5).

    Parameters
    ----------
    n_basis:
        ``N``, the number of basis functions (the paper uses 40).
    alpha_phase:
        ``alpha_1`` of the canonical system (A3) that maps time to phase.
    overlap:
        Value in (0, 1) at which neighbouring Gaussians cross.
    """

    def __init__(self, n_basis: int = 40, alpha_phase: float = ALPHA_PHASE,
                 overlap: float = 0.5) -> None:
        if int(n_basis) != n_basis or not 2 <= n_basis <= MAX_BASIS:
            raise ValueError(f"n_basis must be an integer in [2, {MAX_BASIS}], got {n_basis!r}")
        if not (math.isfinite(alpha_phase) and 0.0 < alpha_phase <= MAX_ALPHA_PHASE):
            raise ValueError(f"alpha_phase must lie in (0, {MAX_ALPHA_PHASE:g}], "
                             f"got {alpha_phase!r}")
        if not 0.0 < overlap < 1.0:
            raise ValueError(f"overlap must lie in (0, 1), got {overlap!r}")
        self.n_basis = int(n_basis)
        self.alpha_phase = float(alpha_phase)
        self.overlap = float(overlap)
        #: times of the centres, normalised by the duration (``u_i``)
        self.center_progress: NDArray[np.float64] = np.linspace(0.0, 1.0, self.n_basis)
        #: ``c_i`` of (A5), in phase units
        self.centers: NDArray[np.float64] = np.exp(-self.alpha_phase * self.center_progress)
        gaps = np.abs(np.diff(self.centers))
        gaps = np.append(gaps, gaps[-1])
        #: ``d_i`` of (A5)
        self.widths: NDArray[np.float64] = math.log(1.0 / self.overlap) / (gaps / 2.0) ** 2

    def activations(self, s: ArrayLike) -> NDArray[np.float64]:
        """Unnormalised ``phi_i(s)``, shape ``(len(s), n_basis)`` (A5)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return np.exp(-self.widths * (s[:, None] - self.centers) ** 2)

    def normalized(self, s: ArrayLike) -> NDArray[np.float64]:
        """``phi_i / sum_j phi_j``, shape ``(len(s), n_basis)`` (the mixture of (A4))."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        z = -self.widths * (s[:, None] - self.centers) ** 2
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        e /= e.sum(axis=1, keepdims=True)
        return e

    def normalized_with_derivative(
        self, s: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The normalised basis and its derivative with respect to ``s``."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        diff = s[:, None] - self.centers
        z = -self.widths * diff**2
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        e /= e.sum(axis=1, keepdims=True)
        dz = -2.0 * self.widths * diff
        de = e * (dz - np.sum(e * dz, axis=1, keepdims=True))
        return e, de

    def n_features(self, approximator: Approximator = "rbfn") -> int:
        """Parameters per dimension: ``N`` (``"rbfn"``) or ``2 N`` (``"lwr"``)."""
        return self.n_basis * (2 if approximator == "lwr" else 1)

    def features(self, s: ArrayLike, approximator: Approximator = "rbfn"
                 ) -> NDArray[np.float64]:
        """The design row of the mixture: ``psi_i`` (rbfn), then ``psi_i (s - c_i)`` (lwr)."""
        psi = self.normalized(s)
        if approximator == "rbfn":
            return psi
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return np.hstack([psi, psi * (s[:, None] - self.centers)])

    def features_with_derivative(self, s: ArrayLike, approximator: Approximator = "rbfn"
                                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`features` and its derivative with respect to ``s``."""
        psi, dpsi = self.normalized_with_derivative(s)
        if approximator == "rbfn":
            return psi, dpsi
        s = np.atleast_1d(np.asarray(s, dtype=float))
        diff = s[:, None] - self.centers
        return np.hstack([psi, psi * diff]), np.hstack([dpsi, dpsi * diff + psi])
