"""Meshes, transforms and colours the views are drawn with (no meshcat connection).

Everything here is pure: triangle meshes for the shapes meshcat lacks (capsules,
z-axis cylinders), OBJ reading, the 4x4 transforms that place a unit marker
(an arrow, a segment) between two points, and the colour codes of the views:

- **force arrow** by its error ``|f_meas - f_d|``: green within the paper's
  ±3 N band, amber within ±5 N, red beyond (:func:`force_error_color`);
- **β** on the elbow: the link's own colour at β = 1 (posture task in charge),
  bright yellow at β = 0 (repulsion in charge) (:func:`beta_color`);
- **closest robot-obstacle segment** by its distance ``L``: red below
  ``L_min``, orange between ``L_min`` and ``L_max``, grey beyond
  (:func:`distance_color`).

Lengths in m, colours as RGB floats in [0, 1].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: force error bands (N): the paper's ±3 N and ±5 N
FORCE_BANDS = (3.0, 5.0)
GREEN = (0.15, 0.75, 0.25)
AMBER = (1.0, 0.62, 0.0)
RED = (0.9, 0.12, 0.1)
GREY = (0.55, 0.55, 0.6)
YELLOW = (1.0, 0.86, 0.1)
BLUE = (0.15, 0.45, 0.95)
ORANGE = (1.0, 0.45, 0.05)


def rgb_int(rgb: tuple[float, ...] | np.ndarray) -> int:
    """``(r, g, b)`` in [0, 1] as the 0xRRGGBB integer meshcat materials take."""
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def force_error_color(error: float, bands: tuple[float, float] = FORCE_BANDS
                      ) -> tuple[float, float, float]:
    """Green within ``bands[0]`` N of the expected force, amber within ``bands[1]``,
    red beyond; grey when the error is unknown (NaN: no sample yet)."""
    e = abs(float(error))
    if not np.isfinite(e):
        return GREY
    if e <= bands[0]:
        return GREEN
    if e <= bands[1]:
        return AMBER
    return RED


def beta_color(beta: float, base: tuple[float, ...]) -> tuple[float, float, float]:
    """``base`` (the link's colour) at β = 1, :data:`YELLOW` at β = 0, linear between."""
    b = float(np.clip(beta if np.isfinite(beta) else 1.0, 0.0, 1.0))
    c = b * np.asarray(base[:3], float) + (1.0 - b) * np.asarray(YELLOW)
    return tuple(float(x) for x in c)


def distance_color(d: float, L_min: float, L_max: float) -> tuple[float, float, float]:
    """Red below ``L_min``, orange up to ``L_max``, grey beyond (m)."""
    if d < L_min:
        return RED
    if d < L_max:
        return ORANGE
    return GREY


# ------------------------------------------------------------------ transforms
def pose(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    """The 4x4 homogeneous transform of rotation ``R`` and translation ``p``."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def rotation_z_to(v: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis onto the unit vector of ``v`` (identity for 0)."""
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return np.eye(3)
    z = np.asarray(v, float) / n
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def along(p0: np.ndarray, p1: np.ndarray, width: float = 1.0) -> np.ndarray:
    """Place a unit marker along z (from z = 0 to 1, unit cross-section) from
    ``p0`` to ``p1``: rotation, translation and the scale ``(width, width, L)``.
    A zero-length segment gets a tiny length (three.js cannot invert scale 0)."""
    p0 = np.asarray(p0, float)
    v = np.asarray(p1, float) - p0
    L = max(float(np.linalg.norm(v)), 1e-6)
    T = pose(rotation_z_to(v), p0)
    T[:3, :3] = T[:3, :3] @ np.diag([width, width, L])
    return T


# ---------------------------------------------------------------------- meshes
def cylinder_mesh(radius: float, half_length: float, n: int = 24
                  ) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder along z, centred at the origin (vertices, faces)."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ring = np.c_[radius * np.cos(a), radius * np.sin(a)]
    V = np.vstack([np.c_[ring, np.full(n, -half_length)], np.c_[ring, np.full(n, half_length)],
                   [[0, 0, -half_length], [0, 0, half_length]]])
    i = np.arange(n)
    j = (i + 1) % n
    F = np.vstack([np.c_[i, j, n + j], np.c_[i, n + j, n + i],
                   np.c_[np.full(n, 2 * n), j, i], np.c_[np.full(n, 2 * n + 1), n + i, n + j]])
    return V, F


def capsule_mesh(radius: float, half_length: float, n: int = 24, m: int = 8
                 ) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along z (MuJoCo's convention: cylinder of ``half_length`` plus two
    hemispheres of ``radius``), centred at the origin (vertices, faces)."""
    rows = []
    for k in range(m + 1):                       # bottom cap, pole to equator
        th = -np.pi / 2 + (np.pi / 2) * k / m
        rows.append((radius * np.cos(th), -half_length + radius * np.sin(th)))
    for k in range(m + 1):                       # top cap, equator to pole
        th = (np.pi / 2) * k / m
        rows.append((radius * np.cos(th), half_length + radius * np.sin(th)))
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    V = np.vstack([np.c_[r * np.cos(a), r * np.sin(a), np.full(n, z)] for r, z in rows])
    F = []
    i = np.arange(n)
    j = (i + 1) % n
    for r in range(len(rows) - 1):
        b0, b1 = r * n, (r + 1) * n
        F.append(np.c_[b0 + i, b0 + j, b1 + j])
        F.append(np.c_[b0 + i, b1 + j, b1 + i])
    return V, np.vstack(F)


def cone_mesh(radius: float, height: float, n: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """A cone along z from its base at z = 0 to its tip at ``height`` (vertices, faces)."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    V = np.vstack([np.c_[radius * np.cos(a), radius * np.sin(a), np.zeros(n)],
                   [[0, 0, height], [0, 0, 0]]])
    i = np.arange(n)
    j = (i + 1) % n
    F = np.vstack([np.c_[i, j, np.full(n, n)], np.c_[np.full(n, n + 1), j, i]])
    return V, F


def read_obj(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and (triangulated, 0-based) faces of a Wavefront OBJ file."""
    V, F = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                V.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                idx = [int(tok.split("/")[0]) - 1 for tok in line.split()[1:]]
                for k in range(1, len(idx) - 1):
                    F.append((idx[0], idx[k], idx[k + 1]))
    return np.asarray(V, float).reshape(-1, 3), np.asarray(F, np.int64).reshape(-1, 3)
