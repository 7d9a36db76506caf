"""The smallest rotation between two directions, in any number of dimensions.

Used by the ``"similarity"`` scaling of :class:`~wbc.learning.dmp.DMP` (the whole
forcing vector is rotated and scaled so that the demonstrated start-to-goal
vector maps onto the new one).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def rotation_between(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Smallest rotation (n x n, det +1) taking the direction of ``a`` onto that of ``b``.

    ``R = I + G + G^2 / (1 + c)`` with ``G = b a^T - a b^T`` for unit ``a, b`` and
    ``c = a . b`` (Rodrigues' formula in n dimensions); for opposite vectors, a half
    turn in a plane containing ``a``.  Zero vectors give the identity.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = a.shape[0]
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0.0 or nb == 0.0:
        return np.eye(n)
    if n == 1:
        return np.eye(1) * (1.0 if a[0] * b[0] > 0.0 else -1.0)
    a, b = a / na, b / nb
    c = float(a @ b)
    if c < -1.0 + 1e-12:
        p = np.zeros(n)
        p[int(np.argmin(np.abs(a)))] = 1.0
        p -= (p @ a) * a
        p /= np.linalg.norm(p)
        return np.eye(n) - 2.0 * np.outer(a, a) - 2.0 * np.outer(p, p)
    g = np.outer(b, a) - np.outer(a, b)
    return np.eye(n) + g + g @ g / (1.0 + c)
