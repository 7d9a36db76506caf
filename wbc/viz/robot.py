"""The robot as meshcat draws it: its URDF visuals (the real meshes) on its links.

:class:`RobotDrawing` reads the visuals of the robot description's URDF (the
same file and ``package://`` mesh folders as the controller's
:class:`~wbc.robot.model.RobotModel`), converts each mesh once to a simplified
triangle mesh (COLLADA through assimp, vertex clustering; cached on disk by
:func:`wbc.world.meshes.cached_obj`, the world's own cache) and places every
link from the full kinematic model: the controlled joints at ``q``, every
other joint at the description's locked pose.

Paths: one group per link, ``<root>/<link>``, holding that link's visuals
``<root>/<link>/<i>`` at their fixed URDF origins; only the link groups move.
"""

from __future__ import annotations

from dataclasses import dataclass

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from wbc.robot.model import RobotModel
from wbc.viz.shapes import cylinder_mesh, pose, read_obj, rgb_int

#: triangle budget per mesh: links moved by the controlled joints, and the others
FACES_MOVING = 5000
FACES_STATIC = 2500


@dataclass
class Visual:
    """One visual of a link: a meshcat geometry at a fixed origin (link frame)."""

    link: str
    index: int
    geometry: mg.Geometry
    rgba: tuple[float, float, float, float]
    origin: np.ndarray      # 4x4


class RobotDrawing:
    """Link poses and visuals of ``robot`` (see the module docstring).

    ``faces``: the triangle budgets (moving links, static links); ``highlight``:
    the links coloured by β (default: the moving links named like an elbow).
    """

    def __init__(self, robot: RobotModel, faces: tuple[int, int] = (FACES_MOVING, FACES_STATIC),
                 highlight: tuple[str, ...] | None = None) -> None:
        from wbc.world.mjcf import Urdf

        self.robot = robot
        self.model: pin.Model = robot.full_model
        self.data = self.model.createData()
        self.q_full = robot.q_full_locked.copy()
        self.q0 = robot.neutral()            #: shown before the first snapshot
        self._idx_q = np.array([self.model.joints[self.model.getJointId(n)].idx_q
                                for n in robot.joint_names])
        controlled = {self.model.getJointId(n) for n in robot.joint_names}
        urdf = Urdf.parse(robot.urdf_path)
        self.links: list[str] = []
        self.frame_ids: dict[str, int] = {}
        self.moving: set[str] = set()
        for name in urdf.links:
            if not self.model.existFrame(name):
                continue
            fid = self.model.getFrameId(name)
            self.links.append(name)
            self.frame_ids[name] = fid
            if controlled & set(self.model.supports[self.model.frames[fid].parentJoint]):
                self.moving.add(name)
        self.visuals: list[Visual] = []
        for name in self.links:
            for i, vis in enumerate(urdf.links[name].visuals):
                v = self._visual(name, i, vis, faces[0] if name in self.moving else faces[1])
                if v is not None:
                    self.visuals.append(v)
        drawn = {v.link for v in self.visuals}
        if highlight is None:
            highlight = tuple(n for n in self.links if n in self.moving and "elbow" in n
                              and n in drawn)
        self.highlight = tuple(highlight)

    def _visual(self, link: str, i: int, vis, max_faces: int) -> Visual | None:
        from wbc.world.meshes import cached_obj
        from wbc.world.mjcf import resolve_mesh_uri, rpy_to_matrix

        rgba = tuple(float(c) for c in (vis.rgba or (0.55, 0.55, 0.55, 1.0)))
        if rgba[3] < 0.5:        # the URDF's translucent helpers (collision spheres)
            return None
        p = vis.params
        if vis.kind == "mesh":
            scale = tuple(float(x) for x in str(p.get("scale", "1 1 1")).split())
            src = resolve_mesh_uri(str(p["filename"]), self.robot)
            V, F = read_obj(cached_obj(src, scale if len(scale) == 3 else (1.0,) * 3, max_faces))
            if len(F) == 0:
                return None
            geom: mg.Geometry = mg.TriangularMeshGeometry(V, F)
        elif vis.kind == "box":
            geom = mg.Box([float(x) for x in str(p["size"]).split()])
        elif vis.kind == "cylinder":
            geom = mg.TriangularMeshGeometry(*cylinder_mesh(float(p["radius"]),
                                                            float(p["length"]) / 2))
        elif vis.kind == "sphere":
            geom = mg.Sphere(float(p["radius"]))
        else:
            return None
        return Visual(link, i, geom, rgba, pose(rpy_to_matrix(vis.origin.rpy), vis.origin.xyz))

    def material(self, v: Visual) -> mg.MeshPhongMaterial:
        """The visual's material (its URDF colour)."""
        # flat shading: the simplified meshes' vertex normals are unreliable
        return mg.MeshPhongMaterial(color=rgb_int(v.rgba), shininess=30.0, flatShading=True)

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World pose (4x4) of every drawn link at controlled joints ``q`` (rad)."""
        qf = self.q_full.copy()
        qf[self._idx_q] = q
        pin.framesForwardKinematics(self.model, self.data, qf)
        return {n: self.data.oMf[fid].homogeneous for n, fid in self.frame_ids.items()}

    def base_color(self, link: str) -> tuple[float, float, float, float]:
        """The colour of ``link``'s first visual."""
        for v in self.visuals:
            if v.link == link:
                return v.rgba
        return (0.55, 0.55, 0.55, 1.0)
