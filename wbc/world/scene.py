"""The scene of a scenario in MJCF: robot, servo, pad, box, stand, partner, obstacles, camera.

NOTES.md section 5 (the experiment): :func:`build_scene` writes the whole world
a scenario describes into one MJCF document, from the controller's own robot
description (:mod:`wbc.world.mjcf`) and each part's module (servo, pad and F/T
sensor, box and stand, the partner's hands, obstacles, camera);
:func:`compile_scene` turns it into a ``mujoco.MjModel``.  What only the built
scene can check is checked here, as a :class:`wbc.errors.ConfigError` naming
the scenario's file, field and value: ``robot.q0`` against the robot's joints
and limits, the pad's tilt for ``box.placement: at_pad``, the box above the
floor, and any model MuJoCo rejects (the field of the element it names).

Frames: world = the robot's URDF root.  Units: SI.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.config.scenario import Scenario
from wbc.errors import ConfigError
from wbc.robot.model import RobotModel
from wbc.world.box import (
    BOX_BODY,
    BOX_GEOM,
    FLOOR_GEOM,
    STAND_GEOM,
    add_box,
    add_contact_sensors,
    add_floor,
    add_stand,
    set_grip_contacts,
)
from wbc.world.camera import CAMERA_NAME, add_camera
from wbc.world.hands import HANDS_BODY, PartnerFrame, add_partner
from wbc.world.mjcf import Mjcf, ModelRejected, RobotParts, add_robot
from wbc.world.obstacles import add_obstacles
from wbc.world.person import Person
from wbc.world.sensors import FT_SITE, PAD_BODY, PAD_GEOM, add_pad
from wbc.world.servo import add_servo

if TYPE_CHECKING:
    import mujoco

#: the pad normal may tilt this much from horizontal for ``placement: at_pad`` (rad)
MAX_PAD_TILT = math.radians(10.0)


@dataclass
class Scene:
    """What :func:`build_scene` wrote and computed: the MJCF document, the
    robot's names in it, the initial joint positions ``q0`` (rad), the box's
    initial centre (m, world) and yaw (rad), the squeeze axis ``u`` (world,
    horizontal, from the pad towards the partner), the partner frame, the
    person and the names of the hands' joints, actuators and geoms."""

    mjcf: Mjcf
    parts: RobotParts
    q0: np.ndarray
    box_center: np.ndarray
    box_yaw: float
    u: np.ndarray
    partner_frame: PartnerFrame
    person: Person
    partner_names: dict[str, list[str]]


def initial_q(sc: Scenario, rm: RobotModel) -> np.ndarray:
    """The initial joint positions (rad): the robot's neutral posture with
    ``robot.q0`` set, each a controlled joint within its limits."""
    q = rm.neutral()
    for k, v in sc.robot.q0.items():
        if k not in rm.joint_index:
            raise sc.error(f"not a controlled joint of the robot (known: {rm.joint_names})",
                           f"robot.q0.{k}", k)
        i = rm.joint_index[k]
        lo, hi = rm.limits.q_min[i], rm.limits.q_max[i]
        if not lo <= v <= hi:
            raise sc.error(f"outside the joint limits [{lo:.4g}, {hi:.4g}] rad",
                           f"robot.q0.{k}", v)
        q[i] = v
    return q


def box_placement(sc: Scenario, rm: RobotModel, q0: np.ndarray) -> tuple[np.ndarray, float]:
    """The box's initial centre (m, world) and yaw (rad): as given, or for
    ``at_pad`` its -x face on the pad at ``q0`` (x along the pad's normal,
    which must be within :data:`MAX_PAD_TILT` of horizontal)."""
    if sc.box.placement != "at_pad":
        p = sc.box.placement
        return np.asarray(p.pos, float), float(p.yaw)
    rm.update(q0)
    M = rm.ee_pose()
    n = M.rotation[:, 2]
    if abs(n[2]) > math.sin(MAX_PAD_TILT):
        raise sc.error(f"box.placement 'at_pad' needs the pad normal (EE z axis) within "
                       f"{math.degrees(MAX_PAD_TILT):.0f} deg of horizontal at q0; it is "
                       f"{math.degrees(math.asin(abs(n[2]))):.1f} deg", "robot.q0",
                       dict(zip(rm.joint_names, np.round(q0, 4).tolist(), strict=True)))
    face = M.translation + n * sc.robot.pad.size[2]
    nh = np.array([n[0], n[1], 0.0]) / math.hypot(n[0], n[1])
    center = face + nh * sc.box.size[0] / 2
    return center, math.atan2(nh[1], nh[0])


def _check_floor(sc: Scenario, center: np.ndarray) -> None:
    """The box starts above the floor (on its stand, which needs some height)
    or, without a stand, at least on it."""
    bottom = float(center[2] - sc.box.size[2] / 2)
    if bottom < sc.floor_z or (sc.box.support and bottom <= sc.floor_z):
        where = "at the pad" if sc.box.placement == "at_pad" else "at box.placement"
        stand = " on its stand" if sc.box.support else ""
        raise sc.error(f"must be below the box's bottom, z = {bottom:.4g} m (the box {where}"
                       f"{stand})", "floor_z", sc.floor_z)


def build_scene(sc: Scenario, rm: RobotModel, *, camera: bool, visual_meshes: bool) -> Scene:
    """Write the scenario's world into an MJCF document (see the module docstring);
    ``camera``: add the depth camera; ``visual_meshes``: the robot's visual meshes."""
    q0 = initial_q(sc, rm)
    ph = sc.physics
    mjcf = Mjcf(sc.name)
    mjcf.option.attrib.update({
        "timestep": repr(ph.timestep), "integrator": ph.integrator, "cone": ph.cone,
        "impratio": repr(ph.impratio), "solver": ph.solver,
        "iterations": str(ph.iterations), "tolerance": repr(ph.tolerance),
        "noslip_iterations": str(ph.noslip_iterations),
        "gravity": " ".join(repr(float(g)) for g in ph.gravity)})
    parts = add_robot(mjcf, rm, visual_meshes=visual_meshes)
    add_servo(mjcf, parts, sc.robot.servo, sc.source)
    add_pad(mjcf, parts.ee_body, sc.robot.pad, sc.robot.servo.gravity_compensation)
    center, yaw = box_placement(sc, rm, q0)
    _check_floor(sc, center)
    add_floor(mjcf, sc.floor_z)
    add_box(mjcf, sc.box, ph.contact, center, yaw)
    if sc.box.support:
        add_stand(mjcf, sc.box, center, yaw, sc.floor_z, ph.contact)
    u = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    R = np.column_stack([u, np.cross([0.0, 0.0, 1.0], u), [0.0, 0.0, 1.0]])
    frame = PartnerFrame(R, center + 0.5 * sc.box.size[0] * u)
    person = Person.sample(sc.partner.seed, sc.partner.params, sc.partner.ideal)
    names = add_partner(mjcf, frame, person, sc.box.size[1])
    set_grip_contacts(mjcf, [PAD_GEOM, *names["geoms"]], sc.box, ph.contact)
    add_obstacles(mjcf, sc.obstacles)
    add_contact_sensors(mjcf, PAD_GEOM, HANDS_BODY, sc.box.support,
                        [o.name for o in sc.obstacles], parts.links[0])
    if camera:
        add_camera(mjcf, sc.camera)
    mjcf.add(mjcf.worldbody, "light", name="sun", pos=[1.0, -1.0, 3.0], dir=[-0.3, 0.3, -1],
             directional=True)
    return Scene(mjcf, parts, q0, center, yaw, u, frame, person, names)


# ------------------------------------------------------------------ MuJoCo's word
def _field_of(name: str, sc: Scenario, parts: RobotParts) -> str | None:
    """The scenario field that wrote the MJCF element ``name``, or None."""
    if name.startswith("obstacle/") or name.startswith("c_robot_"):
        obstacle = name.split("/", 1)[1] if "/" in name else name.removeprefix("c_robot_")
        for i, o in enumerate(sc.obstacles):
            if o.name == obstacle:
                return f"obstacles[{i}]"
    if name in (BOX_BODY, BOX_GEOM, "box_free", "c_pad_box", "c_hand_box", "c_floor_box"):
        return "box"
    if name in (STAND_GEOM, "c_stand_box"):
        return "box.support"
    if name == FLOOR_GEOM:
        return "floor_z"
    if name in (PAD_BODY, PAD_GEOM, FT_SITE, "ft_force", "ft_torque"):
        return "robot.pad"
    if name == HANDS_BODY or name.startswith("partner_"):
        return "partner"
    if name == CAMERA_NAME:
        return "camera"
    if name.startswith("servo_"):
        return "robot.servo"
    if name in parts.links or name in parts.joints:
        return "robot.description"
    return None


def _value_at(sc: Scenario, field: str) -> Any:
    """The value of the dotted ``field`` (``obstacles[0]``, ``robot.pad``) of ``sc``."""
    v: Any = sc
    for part in re.findall(r"[^.\[\]]+", field):
        v = v[int(part)] if part.isdigit() else getattr(v, part)
    return v.model_dump() if hasattr(v, "model_dump") else v


def compile_scene(scene: Scene, sc: Scenario) -> mujoco.MjModel:
    """The scene as a ``mujoco.MjModel``.  A model MuJoCo rejects is a
    :class:`ConfigError` naming the scenario field of the element MuJoCo names
    (``physics`` when it names none but the options), with the field's value."""
    try:
        return scene.mjcf.compile()
    except ModelRejected as exc:
        field = next((f for f in (_field_of(n, sc, scene.parts) for n in exc.names)
                      if f is not None), "physics" if exc.in_option else None)
        if field is None:
            raise ConfigError(exc.reason, file=sc.source) from None
        raise sc.error(exc.reason, field, _value_at(sc, field)) from None
