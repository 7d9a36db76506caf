"""The paper's closed-form redundancy resolution (A16, A24-A28), as a reference.

``q' = J_e^+ x'_e + (I - J_e^+ J_e) [(1 - β) f_o + β f_r]`` with
``f_o = [J_o (I - J_e^+ J_e)]^+ (x'_o - J_o J_e^+ x'_e)`` (A26) and
``f_r = [J_r (I - J_e^+ J_e)]^+ (x'_r - J_r J_e^+ x'_e)`` (A27).
It ignores joint limits.  A strict two-level QP (EE task; then the blended
null-space tasks, minimum norm) equals it at β = 0 and β = 1 (NOTES §3).
"""

from __future__ import annotations

import numpy as np


def paper_closed_form(J_e: np.ndarray, xd_e: np.ndarray, J_o: np.ndarray | None,
                      xd_o: np.ndarray | None, J_r: np.ndarray | None, xd_r: np.ndarray | None,
                      beta: float, rcond: float = 1e-10) -> np.ndarray:
    """(A28): joint velocities (rad/s) from the EE task ``J_e q' = x'_e`` (top) and
    the repulsion ``J_o q' = x'_o`` / posture ``J_r q' = x'_r`` tasks blended by β.
    ``J_o`` or ``J_r`` None (or with no rows) contribute ``f = 0``."""
    n = J_e.shape[1]
    Je_p = np.linalg.pinv(J_e, rcond=rcond)
    N = np.eye(n) - Je_p @ J_e
    q0 = Je_p @ xd_e

    def f(J: np.ndarray | None, xd: np.ndarray | None) -> np.ndarray:
        if J is None or J.shape[0] == 0:
            return np.zeros(n)
        return np.linalg.pinv(J @ N, rcond=rcond) @ (xd - J @ q0)

    return q0 + N @ ((1.0 - beta) * f(J_o, xd_o) + beta * f(J_r, xd_r))
