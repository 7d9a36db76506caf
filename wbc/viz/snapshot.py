"""What a view is fed: one run's fixed description and its instants.

A :class:`RunInfo` is given once per run (a carry with one partner, a teaching
demonstration, the kinematic main job): the scene's bodies other than the
robot (box, partner's hands, obstacles, pad, floor, stand) as
:class:`BodySpec`, the planned DMP path and the repulsion thresholds.
A :class:`Snapshot` is one instant: joint positions, body poses, the EE target
and admittance offset, the squeeze force, β, the closest robot-obstacle pairs
and the latest depth-camera cloud.  Both are plain data (numpy arrays), taken
on the control thread and drawn elsewhere.  World frame, SI units.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class BodySpec:
    """A rigid shape of the scene (not the robot): MuJoCo's geom convention.

    ``kind``: ``box`` (``size`` half-extents), ``sphere`` (radius), ``capsule`` and
    ``cylinder`` (radius, half-length, along z), ``ellipsoid`` (radii), ``plane``
    (half-sizes x, y), ``mesh`` (``vertices``/``faces`` in the geom frame).
    """

    name: str
    kind: str
    size: tuple[float, ...]
    rgba: tuple[float, float, float, float]
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None

    def key(self) -> str:
        """A name that changes when the shape does (so views redraw it)."""
        text = repr((self.kind, tuple(round(float(s), 6) for s in self.size),
                     tuple(round(float(c), 4) for c in self.rgba),
                     None if self.faces is None else len(self.faces)))
        return f"{self.name}-{hashlib.sha1(text.encode()).hexdigest()[:6]}"


@dataclass
class RunInfo:
    """One run's fixed description.

    ``label``: shown in the replay (e.g. ``obstacle, partner 2``); ``kind``:
    ``carry``, ``teaching`` or ``kinematic``; ``bodies``: the scene's shapes;
    ``path``: the planned EE path (N, 3) (the DMP rollout), or None;
    ``L_min``/``L_max``: the repulsion thresholds (m).
    """

    label: str
    kind: str = "carry"
    bodies: list[BodySpec] = field(default_factory=list)
    path: np.ndarray | None = None
    L_min: float = 0.1
    L_max: float = 0.3


@dataclass
class Pair:
    """A closest robot-obstacle pair (world, m)."""

    p_robot: np.ndarray
    p_obstacle: np.ndarray
    distance: float
    link: str = ""


@dataclass
class Snapshot:
    """One instant of a run (see the module docstring).

    ``q``: the controlled joints (rad, the true ones when the simulator is
    read); ``bodies``: name -> 4x4 pose of each :class:`BodySpec`; ``x_d``: the
    DMP target, ``offset``: the admittance offset (the commanded target is
    ``x_d + offset``), ``ee``: the EE position; ``pad``: the EE/pad frame
    (4x4: its z axis is the squeeze axis); ``f_d``/``f_meas``: expected and
    measured squeeze (N, NaN when unknown); ``beta``; ``pairs``: nearest
    first; ``cloud``: the depth camera's points (N, 3) or None; ``voxels``:
    perception's obstacle voxels (M, 3) or None; ``cloud_seq``: the camera frame
    they come from; ``status``: the force controller's status.
    """

    t: float
    q: np.ndarray
    bodies: dict[str, np.ndarray] = field(default_factory=dict)
    x_d: np.ndarray | None = None
    offset: np.ndarray | None = None
    ee: np.ndarray | None = None
    pad: np.ndarray | None = None
    f_d: float = float("nan")
    f_meas: float = float("nan")
    beta: float = 1.0
    pairs: list[Pair] = field(default_factory=list)
    cloud: np.ndarray | None = None
    voxels: np.ndarray | None = None
    cloud_seq: int = -1
    status: str = ""

    @property
    def min_distance(self) -> float:
        """The smallest pair distance (m, +inf without pairs)."""
        return min((p.distance for p in self.pairs), default=float("inf"))
