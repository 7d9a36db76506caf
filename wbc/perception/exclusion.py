"""Stage 4: exclusion regions -- the carried box and the partner's hands are not obstacles.

NOTES.md section 4: "the carried box and the partner's hands sit next to the EE
by design: they must not be taken for obstacles".  They are declared in the
perception config as oriented boxes attached to a robot frame (usually ``ee``,
the robot description's ``ee_frame``): ``center`` (m) and ``rpy`` (rad) of the
box in that frame, ``half_extents`` (m) along the box's own axes, all grown by
``margin`` (m).  A region moves with its frame (placed from the same joint
configuration as the self filter).  Regions in the ``world`` frame (the
config's ``static`` list) are known fixtures of the scene, such as the stand
the box rests on before the lift: not part of the paper's method, but what a
real setup declares rather than lets the robot flinch from.

A point inside a grown box is excluded.  Vectorised over points; a handful of
regions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wbc.errors import ConfigError
from wbc.perception.config import RegionConfig
from wbc.robot.model import RobotModel


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw angles (rad): ``Rz(y) Ry(p) Rx(r)``."""
    return np.asarray(pin.rpy.rpyToMatrix(*map(float, rpy)))


@dataclass(frozen=True)
class Region:
    """One region: ``frame_id`` (-1 = world), pose ``(R, c)`` of the box in that
    frame, ``half`` (3,) half extents grown by the margin (m)."""

    name: str
    frame_id: int
    R: np.ndarray
    c: np.ndarray
    half: np.ndarray


class ExclusionRegions:
    """Frame-attached oriented boxes (see the module docstring)."""

    def __init__(self, robot: RobotModel, regions: Sequence[RegionConfig], margin: float = 0.0,
                 field: str = "exclusion.regions", source: object = None) -> None:
        self.robot = robot
        self.regions: list[Region] = []
        for i, rc in enumerate(regions):
            if rc.frame == "world":
                fid = -1
            elif rc.frame == "ee":
                fid = robot.ee_frame_id
            elif robot.model.existFrame(rc.frame):
                fid = robot.model.getFrameId(rc.frame)
            else:
                raise ConfigError("frame not in the robot model (use 'ee', 'world' or a "
                                  "robot frame)", file=source, field=f"{field}[{i}].frame",
                                  value=rc.frame)
            self.regions.append(Region(rc.name or f"region{i}", fid, rpy_matrix(rc.rpy),
                                       np.asarray(rc.center, float),
                                       np.asarray(rc.half_extents, float) + margin))

    def __len__(self) -> int:
        return len(self.regions)

    def world_boxes(self, data: pin.Data | None) -> list[tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]]:
        """Each region as ``(R_world, center_world, half)`` from the frame
        placements in ``data`` (None: world regions only)."""
        out = []
        for r in self.regions:
            if r.frame_id < 0:
                out.append((r.R, r.c, r.half))
            else:
                if data is None:
                    raise ValueError("frame-attached regions need the frame placements")
                M = data.oMf[r.frame_id]
                out.append((M.rotation @ r.R, M.rotation @ r.c + M.translation, r.half))
        return out

    def mask(self, points: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """(M,) bool: the point (m, world) lies in a region placed by ``data``."""
        P = np.asarray(points, dtype=float)
        out = np.zeros(len(P), dtype=bool)
        for R, c, h in self.world_boxes(data):
            local = np.abs((P - c) @ R)
            out |= np.all(local <= h, axis=1)
        return out
