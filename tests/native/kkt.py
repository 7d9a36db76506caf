"""The KKT check of a box-constrained QP, shared by the exact-level tests."""

from __future__ import annotations

import numpy as np


def kkt_residual(H: np.ndarray, g: np.ndarray, R: np.ndarray, lo: np.ndarray, up: np.ndarray,
                 z: np.ndarray, tol: float = 1e-9) -> tuple[float, float, float, int]:
    """Of ``min 1/2 z^T H z + g^T z, lo <= R z <= up`` at ``z``: the primal
    violation, the stationarity residual and the worst multiplier sign (<= 0 is
    wrong; 0 at the optimum), the multipliers fitted on the rows at a bound by
    least squares, and how many rows are at a bound."""
    r = R @ z
    viol = float(max(np.max(lo - r), np.max(r - up), 0.0))
    at_up = np.isfinite(up) & (np.abs(r - up) <= tol * (1 + np.abs(up)))
    at_lo = np.isfinite(lo) & (np.abs(r - lo) <= tol * (1 + np.abs(lo)))
    act = np.flatnonzero(at_up | at_lo)
    grad = H @ z + g
    if len(act) == 0:
        return viol, float(np.max(np.abs(grad))), 0.0, 0
    lam, *_ = np.linalg.lstsq(R[act].T, -grad, rcond=None)
    stat = float(np.max(np.abs(R[act].T @ lam + grad)))
    sign = np.where(at_up[act], 1.0, -1.0) * lam   # >= 0 at the optimum
    return viol, stat, float(min(np.min(sign), 0.0)), len(act)
