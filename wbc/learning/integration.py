"""Exact discretisation of the DMP's linear spring-damper (A9-A10), and its rollout.

Per dimension, in seconds, with the known input ``u = K g~ + h`` of (A10)::

    y'' = (u - K y - D tau y') / tau^2

The input is held piecewise linear over a step of ``h`` seconds (first-order
hold) and the 2-state system is discretised with a matrix exponential, so the
linear part is exact and the error is O(h^2) in the input alone:
``x_{k+1} = P x_k + a u_k + b u_{k+1}`` with ``x = (y, y')``.
:func:`simulate` runs that recursion over a whole input vectorised
(``scipy.signal.lfilter``); :class:`~wbc.learning.stepper.PhaseStepper` runs it one
control tick at a time with the same coefficients, so both agree to round-off.
:func:`rollout_design` is the response of each unit forcing weight, the design
matrix of the ``"rollout"`` fit (:meth:`wbc.learning.dmp.DMP.fit`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from wbc.config.learning import Approximator
from wbc.learning.basis import GaussianBasis


@lru_cache(maxsize=32)
def discretize(k: float, d: float, tau: float, h: float) -> tuple[float, ...]:
    """Exact first-order-hold discretisation of ``y'' = (u - K y - D tau y') / tau^2``.

    Returns ``(p00, p01, p10, p11, a0, a1, b0, b1)`` with
    ``x_{k+1} = P x_k + a u_k + b u_{k+1}``, ``x = (y, y')``.
    """
    from scipy.linalg import expm

    f = np.zeros((4, 4))
    f[0, 1] = 1.0
    f[1, 0] = -k / tau**2
    f[1, 1] = -d / tau
    f[1, 2] = 1.0 / tau**2
    f[2, 3] = 1.0
    e = expm(f * h)
    g1, g2 = e[:2, 2], e[:2, 3] / h
    a = g1 - g2
    return (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]),
            float(a[0]), float(a[1]), float(g2[0]), float(g2[1]))


def simulate(coeffs: tuple[float, ...], u: NDArray[np.float64], y0: NDArray[np.float64],
             v0: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Run ``x_{k+1} = P x_k + a u_k + b u_{k+1}`` over ``u`` of shape ``(N+1, m)``.

    Vectorised: by Cayley-Hamilton each state component obeys the scalar recursion
    ``x_{k+2} = tr(P) x_{k+1} - det(P) x_k + r_k``, which ``lfilter`` runs in C.
    """
    from scipy.signal import lfilter  # imported here: scipy.signal takes ~0.5 s to import
    p00, p01, p10, p11, a0, a1, b0, b1 = coeffs
    p = np.array([[p00, p01], [p10, p11]])
    n1 = u.shape[0]
    w = (np.array([a0, a1])[:, None, None] * u[None, :-1]
         + np.array([b0, b1])[:, None, None] * u[None, 1:])  # (2, N, m)
    x = np.empty((2, n1, u.shape[1]))
    x[0, 0], x[1, 0] = y0, v0
    if n1 >= 2:
        x[:, 1] = p @ x[:, 0] + w[:, 0]
    if n1 >= 3:
        tr = p00 + p11
        det = p00 * p11 - p01 * p10
        r = w[:, 1:] + np.einsum("ij,jkl->ikl", p - tr * np.eye(2), w[:, :-1])
        zi = np.stack([tr * x[:, 1] - det * x[:, 0], -det * x[:, 1]], axis=1)
        x[:, 2:], _ = lfilter([1.0], [1.0, -tr, det], r, axis=1, zi=zi)
    return x[0], x[1]


@lru_cache(maxsize=4)
def rollout_design(n_basis: int, alpha: float, overlap: float, k: float, d: float, tau: float,
                   h: float, n: int, approximator: Approximator = "rbfn"
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``X`` (the forcing input of each unit weight on the grid ``i h``) and ``G`` (the
    positions it produces from rest), shared by the DMPs of a stage with equal gains."""
    t = np.arange(n) * h
    s = np.exp(-alpha * t / tau)
    x = s[:, None] * GaussianBasis(n_basis, alpha, overlap).features(s, approximator)
    g, _ = simulate(discretize(k, d, tau, h), x, np.zeros(x.shape[1]), np.zeros(x.shape[1]))
    x.setflags(write=False)
    g.setflags(write=False)
    return x, g
