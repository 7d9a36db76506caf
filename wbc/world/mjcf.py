"""URDF to MJCF, at load time: the simulated Baxter from the controller's own URDF.

NOTES.md section 5 (the experiment) needs a world that the controller does not
own; this module builds the robot part of it from the same robot description
(``robots/*.yaml``) the controller's pinocchio model is built from:

- **Every URDF link becomes an MJCF body with the link's name**, fixed links
  included (MuJoCo's URDF importer would fuse them away; we write MJCF, whose
  ``fusestatic`` is off).  So every frame the controller uses (``right_gripper``,
  ``right_hand``, the capsule links, ...) exists in MuJoCo, at the same place.
- **Controlled joints** (``controlled_joints``) become hinge (or slide) joints
  with the URDF's axis, limits and damping.  Every other joint is *baked* into
  its child's placement at its ``locked_pose`` value, exactly as pinocchio's
  ``buildReducedModel`` locks it; the simulated left arm, head and gripper fingers
  therefore hold still.
- **Inertia**: each link's URDF ``<inertial>`` (mass, CoM, full inertia tensor).
- **Collision geometry**: only the simplified capsules of the robot YAML
  (``collision:``), in link frames, geom group 3 (not rendered by the camera):
  the same capsules the controller measures obstacle distances against.
- **Visual geometry**: the URDF's visual meshes, converted from DAE by
  :mod:`wbc.world.meshes` (cached on disk), no collision; geom group 1 on links
  a controlled joint moves, group 2 on the others (the camera renders those once).  URDF
  primitive visuals (box, cylinder, sphere) are kept as primitives.

Frames and units: the world frame is the URDF root (pinocchio's ``universe``);
metres, radians, kilograms.  ``python -m wbc.world.mjcf robots/baxter.yaml``
prints the robot's MJCF.
"""

from __future__ import annotations

import argparse
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from wbc.errors import ConfigError
from wbc.robot.model import RobotModel
from wbc.world.meshes import cached_obj

if TYPE_CHECKING:
    import mujoco

# --------------------------------------------------------------------- contact groups
#: contact bits (MuJoCo ``contype``/``conaffinity``): two geoms touch when one's
#: ``contype`` meets the other's ``conaffinity``.  Each kind below lists the kinds
#: it touches; the table is symmetric.
ROBOT, PAD, BOX, HAND, OBSTACLE, ENV = 1, 2, 4, 8, 16, 32
TOUCHES = {
    ROBOT: BOX | OBSTACLE,
    PAD: BOX | OBSTACLE,
    BOX: PAD | HAND | ENV | ROBOT | OBSTACLE,
    HAND: BOX,
    OBSTACLE: ROBOT | PAD | BOX,
    ENV: BOX,
}
#: geom groups: 0 moving scene objects and 1 moving robot visuals (the camera
#: renders them every frame), 2 static visuals (floor, stand, the robot's fixed
#: links: the camera renders them once), 3 robot collision capsules (hidden)
GROUP_SCENE, GROUP_ROBOT_VISUAL, GROUP_STATIC, GROUP_ROBOT_COLLISION = 0, 1, 2, 3


def contact_attrs(kind: int) -> dict[str, str]:
    """``contype``/``conaffinity`` attributes of a geom of the given kind."""
    return {"contype": str(kind), "conaffinity": str(TOUCHES[kind])}


# ---------------------------------------------------------------------- small maths
def fmt(*v: float) -> str:
    """MJCF number list (17 significant digits: the kinematics test asks for 1e-6 m)."""
    return " ".join(f"{float(x):.17g}" for x in v)


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) to a rotation matrix: Rz(y) Ry(p) Rx(r)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about unit ``axis``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix to a unit quaternion ``(w, x, y, z)`` (MuJoCo's order)."""
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


# --------------------------------------------------------------------------- URDF
@dataclass
class _Origin:
    xyz: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def R(self) -> np.ndarray:
        return rpy_to_matrix(self.rpy)


@dataclass
class _Visual:
    origin: _Origin
    kind: str                       # mesh, box, cylinder, sphere
    params: dict[str, object]
    rgba: tuple[float, float, float, float] | None


@dataclass
class _Link:
    name: str
    mass: float | None = None
    inertial_origin: _Origin | None = None
    inertia: tuple[float, ...] | None = None     # ixx iyy izz ixy ixz iyz
    visuals: list[_Visual] = field(default_factory=list)


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: _Origin
    axis: np.ndarray
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None
    damping: float
    friction: float


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    vals = [float(x) for x in text.split()]
    return np.array(vals if len(vals) == n else (vals + [default] * n)[:n])


def _origin(el: ET.Element | None) -> _Origin:
    if el is None:
        return _Origin()
    return _Origin(_floats(el.get("xyz"), 3), _floats(el.get("rpy"), 3))


@dataclass
class Urdf:
    """The parts of a URDF the world needs: links, joints, materials."""

    name: str
    links: dict[str, _Link]
    joints: dict[str, _Joint]
    root: str

    @classmethod
    def parse(cls, path: Path) -> Urdf:
        tree = ET.parse(path)
        robot = tree.getroot()
        materials: dict[str, tuple[float, ...]] = {}
        for m in robot.findall("material"):
            c = m.find("color")
            if c is not None and m.get("name"):
                materials[m.get("name")] = tuple(_floats(c.get("rgba"), 4, 1.0))
        links: dict[str, _Link] = {}
        for le in robot.findall("link"):
            link = _Link(le.get("name"))
            ine = le.find("inertial")
            if ine is not None and ine.find("mass") is not None:
                link.mass = float(ine.find("mass").get("value"))
                link.inertial_origin = _origin(ine.find("origin"))
                i = ine.find("inertia")
                if i is not None:
                    link.inertia = tuple(float(i.get(k, 0.0)) for k in
                                         ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"))
            for ve in le.findall("visual"):
                g = ve.find("geometry")
                if g is None or len(g) == 0:
                    continue
                shape = g[0]
                rgba = None
                me = ve.find("material")
                if me is not None:
                    c = me.find("color")
                    if c is not None:
                        rgba = tuple(_floats(c.get("rgba"), 4, 1.0))
                    elif me.get("name") in materials:
                        rgba = materials[me.get("name")]
                params = dict(shape.attrib)
                link.visuals.append(_Visual(_origin(ve.find("origin")), shape.tag, params, rgba))
            links[link.name] = link
        joints: dict[str, _Joint] = {}
        for je in robot.findall("joint"):
            lim = je.find("limit")
            dyn = je.find("dynamics")
            j = _Joint(
                name=je.get("name"), type=je.get("type"),
                parent=je.find("parent").get("link"), child=je.find("child").get("link"),
                origin=_origin(je.find("origin")),
                axis=_floats(je.find("axis").get("xyz") if je.find("axis") is not None else None,
                             3) if je.find("axis") is not None else np.array([1.0, 0.0, 0.0]),
                lower=float(lim.get("lower")) if lim is not None and lim.get("lower") else None,
                upper=float(lim.get("upper")) if lim is not None and lim.get("upper") else None,
                effort=float(lim.get("effort")) if lim is not None and lim.get("effort") else None,
                velocity=float(lim.get("velocity")) if lim is not None and lim.get("velocity")
                else None,
                damping=float(dyn.get("damping", 0.0)) if dyn is not None else 0.0,
                friction=float(dyn.get("friction", 0.0)) if dyn is not None else 0.0,
            )
            joints[j.name] = j
        children = {j.child for j in joints.values()}
        roots = [n for n in links if n not in children]
        if len(roots) != 1:
            raise ConfigError(f"a URDF must have exactly one root link, found {roots}", file=path)
        return cls(robot.get("name", "robot"), links, joints, roots[0])


# --------------------------------------------------------------------------- MJCF
class Mjcf:
    """An MJCF document under construction (ElementTree), with a name index."""

    def __init__(self, model: str) -> None:
        self.root = ET.Element("mujoco", model=model)
        self.compiler = ET.SubElement(self.root, "compiler", angle="radian", autolimits="true",
                                      balanceinertia="true")
        self.option = ET.SubElement(self.root, "option")
        self.visual = ET.SubElement(self.root, "visual")
        self.default = ET.SubElement(self.root, "default")
        self.asset = ET.SubElement(self.root, "asset")
        self.worldbody = ET.SubElement(self.root, "worldbody")
        self.contact = ET.SubElement(self.root, "contact")
        self.actuator = ET.SubElement(self.root, "actuator")
        self.sensor = ET.SubElement(self.root, "sensor")
        self._named: dict[tuple[str, str], ET.Element] = {}
        self._meshes: dict[str, str] = {}

    def add(self, parent: ET.Element, tag: str, **attrs: object) -> ET.Element:
        """Add a child element; attribute values are written with ``str`` (lists with
        :func:`fmt`); ``name`` is indexed for :meth:`find`."""
        a = {}
        for k, v in attrs.items():
            if v is None:
                continue
            if isinstance(v, (list, tuple, np.ndarray)):
                v = fmt(*v)
            elif isinstance(v, bool):
                v = "true" if v else "false"
            elif isinstance(v, float):
                v = fmt(v)
            a[k.rstrip("_")] = str(v)
        el = ET.SubElement(parent, tag, a)
        if "name" in a:
            self._named[(tag, a["name"])] = el
        return el

    def find(self, tag: str, name: str) -> ET.Element:
        return self._named[(tag, name)]

    def mesh_asset(self, file: Path) -> str:
        """Name of a mesh asset for ``file`` (added once)."""
        key = str(file)
        if key not in self._meshes:
            name = f"mesh{len(self._meshes)}_{file.stem}"
            self.add(self.asset, "mesh", name=name, file=key, inertia="shell")
            self._meshes[key] = name
        return self._meshes[key]

    def to_xml(self) -> str:
        ET.indent(self.root)
        return ET.tostring(self.root, encoding="unicode")

    def compile(self) -> mujoco.MjModel:
        """Compile to a ``mujoco.MjModel``; a model MuJoCo rejects is a
        :class:`ModelRejected` (a ConfigError) with the element names it quotes."""
        import mujoco

        xml = self.to_xml()
        try:
            return mujoco.MjModel.from_xml_string(xml)
        except ValueError as exc:
            raise ModelRejected(str(exc), xml) from None


class ModelRejected(ConfigError):
    """MuJoCo rejected a generated model: ``text`` is its message, ``names`` the
    element names it quotes (``Element name 'box'``, ``unrecognized name 'stand'``)
    or that stand on the line of ``xml`` it names, ``in_option`` whether it is
    about ``<option>`` (the physics settings)."""

    def __init__(self, text: str, xml: str = "") -> None:
        self.text = "; ".join(s.strip() for s in text.splitlines() if s.strip())
        lines = xml.splitlines()
        named = [lines[int(n) - 1].strip() for n in re.findall(r"line (\d+)", text)
                 if 0 < int(n) <= len(lines)]
        self.names = re.findall(r"name '([^']*)'", text) + [
            m for line in named for m in re.findall(r' name="([^"]*)"', line)]
        self.in_option = " in option" in text or any(x.startswith("<option") for x in named)
        super().__init__(f"MuJoCo rejected the generated model: {self.text}")


# ------------------------------------------------------------------------ the robot
@dataclass
class RobotParts:
    """What :func:`add_robot` wrote: names the world uses to find things."""

    joints: list[str]                  #: controlled joints, in the controller's order
    links: list[str]                   #: every URDF link (an MJCF body of the same name)
    moving_links: list[str]            #: links moved by a controlled joint
    capsule_geoms: list[tuple[str, str]]   #: (geom name, link) of each collision capsule
    effort: np.ndarray                 #: URDF effort limits of the controlled joints (N m)
    velocity: np.ndarray               #: URDF velocity limits (rad/s)
    damping: np.ndarray                #: URDF joint damping (N m s/rad)
    ee_body: str                       #: the EE frame's body (robot YAML ``ee_frame``)


def resolve_mesh_uri(uri: str, robot: RobotModel) -> Path:
    """``package://pkg/path`` (against the robot's mesh dirs), ``file://`` or relative."""
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        for d in robot.mesh_dirs:
            p = Path(d) / rest
            if p.is_file():
                return p.resolve()
        raise ConfigError("visual mesh not found under the robot's mesh_dirs",
                          file=robot.source, field="urdf.mesh_dirs", value=uri)
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    p = Path(robot.urdf_path).parent / uri
    if not p.is_file():
        raise ConfigError("visual mesh not found", file=robot.source, field="urdf", value=uri)
    return p


def add_robot(mjcf: Mjcf, robot: RobotModel, *, visual_meshes: bool = True,
              faces_moving: int = 500, faces_static: int = 300,
              robot_rgba: tuple[float, ...] | None = None) -> RobotParts:
    """Write the robot of ``robot`` (its URDF + YAML) into ``mjcf``'s worldbody.

    See the module docstring.  The robot's root link is placed at the world
    origin.  Visual meshes of links moved by a controlled joint are simplified
    to at most ``faces_moving`` triangles each, the others (torso, pedestal,
    head, the locked arm) to ``faces_static``.  Returns the names the world needs.
    """
    urdf = Urdf.parse(Path(robot.urdf_path))
    cfg = robot.config
    controlled = list(robot.joint_names)
    by_parent: dict[str, list[_Joint]] = {}
    for j in urdf.joints.values():
        by_parent.setdefault(j.parent, []).append(j)
    for v in by_parent.values():
        v.sort(key=lambda j: j.name)
    locked = dict(cfg.locked_pose)
    collision = {link: caps for link, caps in cfg.collision.items()}
    capsule_geoms: list[tuple[str, str]] = []
    moving: list[str] = []
    links: list[str] = []

    def write_link(parent_el: ET.Element, link: _Link, moving_here: bool) -> None:
        links.append(link.name)
        if moving_here:
            moving.append(link.name)
        body = parent_el
        if link.mass is not None and link.mass > 0:
            o = link.inertial_origin or _Origin()
            ixx, iyy, izz, ixy, ixz, iyz = link.inertia or (1e-8, 1e-8, 1e-8, 0, 0, 0)
            inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            inertia = o.R @ inertia @ o.R.T            # the URDF's inertial frame -> link frame
            floor = 1e-9 - min(0.0, float(np.linalg.eigvalsh(inertia)[0]))
            if np.linalg.eigvalsh(inertia)[0] < 1e-9:  # some URDF links give zero inertia
                inertia = inertia + floor * np.eye(3)
            mjcf.add(body, "inertial", pos=o.xyz, mass=link.mass,
                     fullinertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1],
                                  inertia[0, 2], inertia[1, 2]])
        for i, cap in enumerate(collision.get(link.name, [])):
            a, b = np.asarray(cap.a, float), np.asarray(cap.b, float)
            name = f"capsule/{link.name}/{i}"
            attrs = dict(group=GROUP_ROBOT_COLLISION, rgba=(0.9, 0.6, 0.1, 0.4),
                         **contact_attrs(ROBOT))
            if np.linalg.norm(b - a) < 1e-6:
                mjcf.add(body, "geom", name=name, type="sphere", pos=a, size=[cap.radius], **attrs)
            else:
                mjcf.add(body, "geom", name=name, type="capsule", fromto=[*a, *b],
                         size=[cap.radius], **attrs)
            capsule_geoms.append((name, link.name))
        if visual_meshes:
            for i, vis in enumerate(link.visuals):
                _add_visual(mjcf, robot, body, f"visual/{link.name}/{i}", vis,
                            faces_moving if moving_here else faces_static, robot_rgba,
                            GROUP_ROBOT_VISUAL if moving_here else GROUP_STATIC)
        for j in by_parent.get(link.name, []):
            child = urdf.links[j.child]
            R, p = j.origin.R, j.origin.xyz
            is_dof = j.name in controlled
            if not is_dof and j.type in ("revolute", "continuous"):
                R = R @ axis_angle(j.axis, locked.get(j.name, 0.0))
            elif not is_dof and j.type == "prismatic":
                p = p + R @ (np.asarray(j.axis) / np.linalg.norm(j.axis) * locked.get(j.name, 0.0))
            cb = mjcf.add(body, "body", name=child.name, pos=p, quat=matrix_to_quat(R))
            if is_dof:
                kind = {"revolute": "hinge", "continuous": "hinge", "prismatic": "slide"}[j.type]
                rng = [j.lower, j.upper] if (j.type != "continuous" and j.lower is not None
                                             and j.upper is not None) else None
                mjcf.add(cb, "joint", name=j.name, type=kind, axis=j.axis / np.linalg.norm(j.axis),
                         range=rng, damping=j.damping, frictionloss=j.friction or None)
            write_link(cb, child, moving_here or is_dof)

    root_el = mjcf.add(mjcf.worldbody, "body", name=urdf.root, pos=[0, 0, 0])
    write_link(root_el, urdf.links[urdf.root], False)

    missing = [j for j in controlled if j not in urdf.joints]
    if missing:
        raise ConfigError("controlled joints missing from the URDF", file=robot.source,
                          field="controlled_joints", value=missing)
    js = [urdf.joints[j] for j in controlled]
    return RobotParts(
        joints=controlled, links=links, moving_links=moving, capsule_geoms=capsule_geoms,
        effort=np.array([j.effort if j.effort else np.inf for j in js]),
        velocity=np.array([j.velocity if j.velocity else np.inf for j in js]),
        damping=np.array([j.damping for j in js]),
        ee_body=cfg.ee_frame,
    )


def _add_visual(mjcf: Mjcf, robot: RobotModel, body: ET.Element, name: str, vis: _Visual,
                max_faces: int, rgba_override: tuple[float, ...] | None, group: int) -> None:
    rgba = rgba_override or vis.rgba or (0.55, 0.55, 0.55, 1.0)
    common = dict(group=group, contype=0, conaffinity=0, rgba=rgba,
                  pos=vis.origin.xyz, quat=matrix_to_quat(vis.origin.R))
    p = vis.params
    if vis.kind == "mesh":
        scale = tuple(_floats(str(p["scale"]), 3, 1.0)) if "scale" in p else (1.0, 1.0, 1.0)
        src = resolve_mesh_uri(str(p["filename"]), robot)
        obj = cached_obj(src, scale, max_faces)
        mjcf.add(body, "geom", name=name, type="mesh", mesh=mjcf.mesh_asset(obj), **common)
    elif vis.kind == "box":
        mjcf.add(body, "geom", name=name, type="box", size=_floats(str(p["size"]), 3) / 2, **common)
    elif vis.kind == "cylinder":
        mjcf.add(body, "geom", name=name, type="cylinder",
                 size=[float(p["radius"]), float(p["length"]) / 2], **common)
    elif vis.kind == "sphere":
        mjcf.add(body, "geom", name=name, type="sphere", size=[float(p["radius"])], **common)


def robot_mjcf(robot: RobotModel, visual_meshes: bool = True) -> tuple[Mjcf, RobotParts]:
    """The robot alone, as an MJCF document (for inspection and tests)."""
    mjcf = Mjcf(robot.config.name)
    parts = add_robot(mjcf, robot, visual_meshes=visual_meshes)
    return mjcf, parts


def main(argv: list[str] | None = None) -> None:
    from wbc.robot.model import load_robot

    ap = argparse.ArgumentParser(description="Print the MJCF of a robot description.")
    ap.add_argument("robot", type=Path, help="robot description YAML, e.g. robots/baxter.yaml")
    ap.add_argument("--no-meshes", action="store_true", help="collision capsules only")
    args = ap.parse_args(argv)
    mjcf, _ = robot_mjcf(load_robot(args.robot), visual_meshes=not args.no_meshes)
    print(mjcf.to_xml())


if __name__ == "__main__":
    main()
