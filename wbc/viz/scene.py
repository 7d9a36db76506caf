"""The drawing: which meshcat objects a run needs, and where each is at an instant.

:class:`Scene` is the one place that decides what is drawn and how; the live
view and the recorder only carry its output to meshcat.  For each run
(:meth:`Scene.begin_run`) it lists the objects to create; for each
:class:`~wbc.viz.snapshot.Snapshot` (:meth:`Scene.frame`) it returns a
:class:`Frame`: node transforms (with scale), visibilities and colours.

What is drawn (paths under ``/meshcat/wbc``):

========================  ==============================================================
``robot/<link>/<i>``      the robot's URDF visuals; the elbow links coloured by β
                          (own colour at β = 1, yellow at β = 0)
``bodies/<name>-<hash>``  box, partner's hands, obstacles, pad, stand, floor
``path/<run>``            the planned DMP path (dark green line)
``dmp``                   the DMP target ``x_d`` (small white sphere)
``target``                the commanded target ``x_d + Δx`` (blue sphere)
``offset``                the admittance offset Δx from ``x_d`` (purple, drawn
                          :data:`OFFSET_GAIN` times longer)
``force/{shaft,head}``    the measured squeeze at the pad along its axis
                          (:data:`FORCE_SCALE` m per N), green / amber / red by the
                          error (±3 N, ±5 N)
``force/expected``        a disc where the arrow would end at the expected force
``closest/{seg,a,b}``     the closest robot-obstacle segment, red below ``L_min``,
                          orange below ``L_max``, grey beyond
``cloud``, ``voxels``     the depth camera's points (grey) and perception's obstacle
                          voxels (orange)
========================  ==============================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field

import meshcat.geometry as mg
import numpy as np

from wbc.viz.robot import RobotDrawing
from wbc.viz.shapes import (
    BLUE,
    GREY,
    along,
    beta_color,
    capsule_mesh,
    cone_mesh,
    cylinder_mesh,
    distance_color,
    force_error_color,
    pose,
    rgb_int,
)
from wbc.viz.snapshot import BodySpec, RunInfo, Snapshot

ROOT = "/meshcat/wbc"
#: metres of arrow per newton of squeeze
FORCE_SCALE = 0.01
#: the admittance offset is drawn this many times longer than it is
OFFSET_GAIN = 5.0
#: the closest pair is drawn while nearer than this (m)
SHOW_PAIR_WITHIN = 1.0
#: at most this many cloud points are drawn (the rest are subsampled away)
MAX_CLOUD_POINTS = 20000

_HEAD = 0.025        # arrow head length (m)


@dataclass
class Frame:
    """Node states at one instant: ``transforms`` (path -> 4x4, may scale),
    ``visible`` (path -> bool), ``colors`` (mesh path -> RGBA)."""

    t: float
    transforms: dict[str, np.ndarray] = field(default_factory=dict)
    visible: dict[str, bool] = field(default_factory=dict)
    colors: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)


def _unit_z_cylinder() -> mg.TriangularMeshGeometry:
    V, F = cylinder_mesh(1.0, 0.5)
    return mg.TriangularMeshGeometry(V + [0.0, 0.0, 0.5], F)


def body_geometry(b: BodySpec) -> mg.Geometry:
    """A meshcat geometry for a scene body (in its own frame)."""
    s = b.size
    if b.kind == "box":
        return mg.Box([2 * s[0], 2 * s[1], 2 * s[2]])
    if b.kind == "sphere":
        return mg.Sphere(s[0])
    if b.kind == "ellipsoid":
        return mg.Ellipsoid(list(s[:3]))
    if b.kind == "capsule":
        return mg.TriangularMeshGeometry(*capsule_mesh(s[0], s[1]))
    if b.kind == "cylinder":
        return mg.TriangularMeshGeometry(*cylinder_mesh(s[0], s[1]))
    if b.kind == "plane":
        return mg.Box([2 * s[0], 2 * s[1], 0.002])
    if b.kind == "mesh" and b.vertices is not None:
        return mg.TriangularMeshGeometry(b.vertices, b.faces)
    raise ValueError(f"cannot draw a body of kind {b.kind!r}")


def phong(rgba: tuple[float, ...], **kw) -> mg.MeshPhongMaterial:
    """A Phong material of colour ``rgba`` (translucent when alpha < 1)."""
    a = float(rgba[3]) if len(rgba) > 3 else 1.0
    return mg.MeshPhongMaterial(color=rgb_int(rgba), opacity=a, transparent=a < 1.0, **kw)


class Scene:
    """What is drawn, for one robot (see the module docstring)."""

    def __init__(self, robot: RobotDrawing) -> None:
        self.robot = robot
        self.runs: list[RunInfo] = []
        self._body_paths: dict[str, str] = {}          # BodySpec.key() -> path
        self._run_bodies: list[dict[str, str]] = []    # per run: body name -> path
        self._run_paths: list[str | None] = []
        self._hl = {f"{ROOT}/robot/{v.link}/{v.index}": v.rgba for v in robot.visuals
                    if v.link in robot.highlight}

    # ---------------------------------------------------------------- objects
    def static_objects(self) -> dict[str, mg.Object]:
        """Objects every run shares: the robot's visuals and the markers."""
        out: dict[str, mg.Object] = {}
        for v in self.robot.visuals:
            out[f"{ROOT}/robot/{v.link}/{v.index}"] = mg.Mesh(v.geometry, self.robot.material(v))
        unit = _unit_z_cylinder()
        out[f"{ROOT}/dmp"] = mg.Mesh(mg.Sphere(0.008), phong((0.95, 0.95, 0.95, 1.0)))
        out[f"{ROOT}/target"] = mg.Mesh(mg.Sphere(0.014), phong((*BLUE, 0.85)))
        out[f"{ROOT}/offset"] = mg.Mesh(unit, phong((0.6, 0.2, 0.85, 1.0)))
        out[f"{ROOT}/force/shaft"] = mg.Mesh(unit, phong((*GREY, 1.0)))
        out[f"{ROOT}/force/head"] = mg.Mesh(mg.TriangularMeshGeometry(*cone_mesh(0.014, _HEAD)),
                                            phong((*GREY, 1.0)))
        out[f"{ROOT}/force/expected"] = mg.Mesh(
            mg.TriangularMeshGeometry(*cylinder_mesh(0.02, 0.0015)),
            phong((1.0, 1.0, 1.0, 0.55)))
        out[f"{ROOT}/closest/seg"] = mg.Mesh(unit, phong((*GREY, 1.0)))
        out[f"{ROOT}/closest/a"] = mg.Mesh(mg.Sphere(0.01), phong((*GREY, 1.0)))
        out[f"{ROOT}/closest/b"] = mg.Mesh(mg.Sphere(0.01), phong((*GREY, 1.0)))
        return out

    def marker_paths(self) -> list[str]:
        """The markers (hidden until a snapshot places them)."""
        return [p for p in self.static_objects_paths() if not p.startswith(f"{ROOT}/robot/")]

    def static_objects_paths(self) -> list[str]:
        return [f"{ROOT}/robot/{v.link}/{v.index}" for v in self.robot.visuals] + [
            f"{ROOT}/{p}" for p in ("dmp", "target", "offset", "force/shaft", "force/head",
                                    "force/expected", "closest/seg", "closest/a",
                                    "closest/b")]

    def idle_frame(self) -> Frame:
        """The robot at its reference posture, every marker hidden (before a run)."""
        fr = Frame(0.0)
        for name, P in self.robot.link_poses(self.robot.q0).items():
            fr.transforms[f"{ROOT}/robot/{name}"] = P
        for p in self.marker_paths():
            fr.visible[p] = False
        return fr

    def begin_run(self, info: RunInfo) -> dict[str, mg.Object]:
        """Register a run; return the objects it needs that do not exist yet."""
        new: dict[str, mg.Object] = {}
        names: dict[str, str] = {}
        for b in info.bodies:
            key = b.key()
            path = self._body_paths.get(key)
            if path is None:
                path = f"{ROOT}/bodies/{key}"
                self._body_paths[key] = path
                new[path] = mg.Mesh(body_geometry(b), phong(b.rgba))
            names[b.name] = path
        run = len(self.runs)
        path_node = None
        if info.path is not None and len(info.path) >= 2:
            path_node = f"{ROOT}/path/{run}"
            pts = np.asarray(info.path, np.float32).T
            new[path_node] = mg.Line(mg.PointsGeometry(pts, color=np.tile(
                np.array([[0.05], [0.45], [0.15]], np.float32), (1, pts.shape[1]))),
                mg.LineBasicMaterial(vertexColors=True, linewidth=2))
        self.runs.append(info)
        self._run_bodies.append(names)
        self._run_paths.append(path_node)
        return new

    @property
    def run_index(self) -> int:
        return len(self.runs) - 1

    def per_run_paths(self) -> list[str]:
        """Every node shown in some runs only (bodies, DMP paths)."""
        return sorted(set(self._body_paths.values())
                      | {p for p in self._run_paths if p is not None})

    @staticmethod
    def cloud_object(points: np.ndarray, color: tuple[float, float, float],
                     size: float = 0.008) -> mg.Object:
        """A point cloud object (subsampled to :data:`MAX_CLOUD_POINTS`)."""
        P = np.asarray(points, np.float32)
        if len(P) > MAX_CLOUD_POINTS:
            P = P[:: int(np.ceil(len(P) / MAX_CLOUD_POINTS))]
        C = np.tile(np.asarray(color, np.float32)[:, None], (1, len(P)))
        return mg.PointCloud(P.T, C, size=size)

    # ----------------------------------------------------------------- frames
    def frame(self, s: Snapshot) -> Frame:
        """Node states for snapshot ``s`` of the current run."""
        fr = Frame(s.t)
        T, vis, col = fr.transforms, fr.visible, fr.colors
        run = self.run_index
        info = self.runs[run] if run >= 0 else RunInfo("")
        for name, P in self.robot.link_poses(s.q).items():
            T[f"{ROOT}/robot/{name}"] = P
        for path, base in self._hl.items():
            col[path] = (*beta_color(s.beta, base), 1.0)
        mine = self._run_bodies[run] if run >= 0 else {}
        for path in self._body_paths.values():
            vis[path] = False
        for name, path in mine.items():
            P = s.bodies.get(name)
            vis[path] = P is not None
            if P is not None:
                T[path] = P
        for i, p in enumerate(self._run_paths):
            if p is not None:
                vis[p] = i == run
        # targets and the admittance offset
        has_x = s.x_d is not None
        vis[f"{ROOT}/dmp"] = vis[f"{ROOT}/target"] = has_x
        off = np.zeros(3) if s.offset is None else np.asarray(s.offset, float)
        vis[f"{ROOT}/offset"] = has_x and float(np.linalg.norm(off)) > 1e-5
        if has_x:
            x = np.asarray(s.x_d, float)
            T[f"{ROOT}/dmp"] = pose(p=x)
            T[f"{ROOT}/target"] = pose(p=x + off)
            T[f"{ROOT}/offset"] = along(x, x + OFFSET_GAIN * off, width=0.003)
        # the squeeze force at the pad
        f_ok = bool(s.pad is not None and np.isfinite(s.f_meas))
        for k in ("shaft", "head"):
            vis[f"{ROOT}/force/{k}"] = f_ok
        vis[f"{ROOT}/force/expected"] = bool(s.pad is not None and np.isfinite(s.f_d))
        if s.pad is not None:
            R, o = s.pad[:3, :3], s.pad[:3, 3]
            z = R[:, 2]
            if f_ok:
                L = max(FORCE_SCALE * abs(s.f_meas), 1e-3)
                d = z if s.f_meas >= 0 else -z
                tip = o + L * d
                base = tip - min(_HEAD, 0.6 * L) * d
                T[f"{ROOT}/force/shaft"] = along(o, base, width=0.006)
                Rh = R if s.f_meas >= 0 else R @ np.diag([1.0, -1.0, -1.0])
                T[f"{ROOT}/force/head"] = pose(Rh, base)
                c = (*force_error_color(s.f_meas - s.f_d), 1.0)
                col[f"{ROOT}/force/shaft"] = col[f"{ROOT}/force/head"] = c
            if np.isfinite(s.f_d):
                T[f"{ROOT}/force/expected"] = pose(R, o + FORCE_SCALE * s.f_d * z)
        # the closest robot-obstacle pair
        near = s.pairs[0] if s.pairs and s.pairs[0].distance < SHOW_PAIR_WITHIN else None
        for k in ("seg", "a", "b"):
            vis[f"{ROOT}/closest/{k}"] = near is not None
        if near is not None:
            a, b = np.asarray(near.p_robot, float), np.asarray(near.p_obstacle, float)
            T[f"{ROOT}/closest/seg"] = along(a, b, width=0.003)
            T[f"{ROOT}/closest/a"] = pose(p=a)
            T[f"{ROOT}/closest/b"] = pose(p=b)
            c = (*distance_color(near.distance, info.L_min, info.L_max), 1.0)
            for k in ("seg", "a", "b"):
                col[f"{ROOT}/closest/{k}"] = c
        return fr


def camera_setup(vis, target: tuple[float, float, float] = (0.45, -0.4, 0.05),
                 eye: tuple[float, float, float] = (1.4, -1.5, 0.6)) -> None:
    """Point meshcat's default camera from ``eye`` at ``target`` (world, m), hide the
    grid at z = 0 (the floor is drawn) and set a light background."""
    t = np.asarray(target, float)
    e = np.asarray(eye, float) - t
    vis["/Cameras/default"].set_transform(pose(p=t))
    # the camera lives in a y-up frame rotated from the z-up world
    vis["/Cameras/default/rotated/<object>"].set_property("position",
                                                          [e[0], e[2], -e[1]])
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", [0.93, 0.95, 0.98])
    vis["/Background"].set_property("bottom_color", [0.72, 0.76, 0.82])
