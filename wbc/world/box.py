"""The carried box: a free rigid body held only by friction, and its event monitor.

NOTES.md section 5: the box is squeezed between the robot's EE pad and the
partner's hands and carried.  Nothing glues it: it is a free MuJoCo body
(mass, size, Coulomb friction ``mu``), touched by the pad, the palms, a stand it
starts on, and the floor.  Held from two vertical faces by friction, it needs
a normal (squeeze) force of at least ``N* = m g / (2 mu)`` on each face
(each face carries half the weight when both sides lift equally); below it
the box slips and falls.  A normal force above ``crush_force`` crushes it.

Contact model (docs/world.md has the figures): elliptic friction cones with
``impratio`` 10 (MuJoCo's soft contacts otherwise let a squeezed box creep),
``condim`` 4 (sliding + torsional friction), ``solimp`` (0.95, 0.99, 1 mm) and
``solref`` (0.02 s, 1) for the box.  The holding contacts are compliant
layers (the pad's rubber, the palms' skin: ``grip_solref`` 0.04 s), and the
stand is overdamped (``support_solref`` (0.02 s, 3)): their geoms outrank the
box's ``priority``, so their parameters (with the box's friction) are used
with it (:func:`set_grip_contacts`).  With one stiff contact (0.01 s) the
squeezed pad sat 0.05 mm deep on its four corner points and, rocking by a
fraction of a milliradian, lost the box for single 2 ms steps (the F/T read
~0 N for a sample); and the box chattered on the stand's edge as it was
lifted off.

The monitor reads MuJoCo contact sensors (net pad-box and hands-box forces,
box-support contact; computed by the engine at every step) at the world's actor
rate and records the events of :mod:`wbc.world.events` (grasp, lift, slip, drop, crush) with their
time; they are ground truth for evaluation, never given to the controller.

Frames: the box frame has x along the squeeze axis (from the pad towards the
partner), z up; the world frame is the robot's URDF root.  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from wbc.world.mjcf import (
    BOX,
    ENV,
    GROUP_SCENE,
    GROUP_STATIC,
    OBSTACLE,
    PAD,
    ROBOT,
    contact_attrs,
)

if TYPE_CHECKING:
    import mujoco

    from wbc.config.scenario import BoxConfig, ContactConfig
    from wbc.world.events import EventLog
    from wbc.world.mjcf import Mjcf

BOX_BODY = "box"
#: prefix of the contact sensors of each obstacle on the box
BOX_SENSOR = "c_box_"
BOX_GEOM = "box"
STAND_GEOM = "stand"
FLOOR_GEOM = "floor"


def slip_threshold(mass: float, friction: float, g: float = 9.81) -> float:
    """Squeeze force (N) below which a box held from two faces slips: ``m g / (2 mu)``."""
    return mass * g / (2.0 * friction)


def add_box(mjcf: Mjcf, cfg: BoxConfig, contact: ContactConfig, center: np.ndarray,
            yaw: float) -> None:
    """Write the box (a free body at ``center``, m, turned by ``yaw``, rad)."""
    sx, sy, sz = cfg.size
    body = mjcf.add(mjcf.worldbody, "body", name=BOX_BODY, pos=center,
                    euler=[0.0, 0.0, yaw])
    mjcf.add(body, "freejoint", name="box_free")
    mjcf.add(body, "geom", name=BOX_GEOM, type="box", size=[sx / 2, sy / 2, sz / 2],
             mass=cfg.mass, rgba=(0.76, 0.60, 0.42, 1.0), group=GROUP_SCENE, priority=1,
             friction=[cfg.friction, contact.torsional, 0.0001], condim=contact.condim,
             solref=list(contact.solref), solimp=list(contact.solimp), margin=contact.margin,
             **contact_attrs(BOX))


def set_grip_contacts(mjcf: Mjcf, geoms: list[str], cfg: BoxConfig,
                      contact: ContactConfig) -> None:
    """Make the holding contacts (the pad's and the palms' geoms ``geoms`` on the
    box) compliant layers: a higher ``priority`` than the box's, so their
    parameters are used with it: the box's friction, condim and solimp, and
    ``contact.grip_solref``."""
    if contact.grip_solref is not None:
        for g in geoms:
            _own_contact(mjcf, g, cfg, contact, contact.grip_solref)


def _own_contact(mjcf: Mjcf, geom: str, cfg: BoxConfig, contact: ContactConfig,
                 solref: tuple[float, float], friction: float | None = None) -> None:
    """Give ``geom``'s contacts with the box ``solref`` and ``friction`` (default:
    the box's), the box's other parameters."""
    from wbc.world.mjcf import fmt

    mu = cfg.friction if friction is None else friction
    mjcf.find("geom", geom).attrib.update({
        "priority": "2", "friction": fmt(mu, contact.torsional, 0.0001),
        "condim": str(contact.condim), "solref": fmt(*solref),
        "solimp": fmt(*contact.solimp), "margin": fmt(contact.margin)})


def add_stand(mjcf: Mjcf, cfg: BoxConfig, center: np.ndarray, yaw: float,
              floor_z: float, contact: ContactConfig | None = None) -> None:
    """A static stand from the floor to the box's bottom face, ``support_size`` of
    its footprint (so the pad and the palms, on the box's side faces, never touch it)."""
    sx, sy, sz = cfg.size
    top = float(center[2] - sz / 2)
    h = top - floor_z
    if h <= 0:
        return
    k = cfg.support_size
    mjcf.add(mjcf.worldbody, "geom", name=STAND_GEOM, type="box",
             size=[k * sx / 2, k * sy / 2, h / 2], pos=[center[0], center[1], floor_z + h / 2],
             euler=[0.0, 0.0, yaw], rgba=(0.45, 0.45, 0.5, 1.0), group=GROUP_STATIC,
             **contact_attrs(ENV))
    if contact is not None and (contact.support_solref is not None
                                or contact.support_friction is not None):
        _own_contact(mjcf, STAND_GEOM, cfg, contact, contact.support_solref or contact.solref,
                     contact.support_friction)


def add_floor(mjcf: Mjcf, floor_z: float) -> None:
    mjcf.add(mjcf.worldbody, "geom", name=FLOOR_GEOM, type="plane", size=[4, 4, 0.1],
             pos=[0, 0, floor_z], rgba=(0.6, 0.6, 0.6, 1.0), group=GROUP_STATIC,
             **contact_attrs(ENV))


@dataclass
class ContactSums:
    """What the contacts say at one instant (N, normal forces)."""

    pad: float = 0.0           #: pad on box
    hand: float = 0.0          #: palms on box
    support: bool = False      #: box touches the stand or the floor
    floor: bool = False        #: box touches the floor
    robot_obstacle: bool = False   #: a robot geom touches an obstacle
    #: obstacles touching the box now, with the magnitude of the net contact force
    #: each exerts on it (N)
    box_obstacle: dict[str, float] = field(default_factory=dict)


def add_contact_sensors(mjcf: Mjcf, ee_pad_geom: str, hands_body: str, stand: bool,
                        obstacles: list[str], robot_root: str) -> None:
    """MuJoCo contact sensors (computed in C at every step) for the monitor:
    net pad-box and hands-box forces, box-support and robot-obstacle contact,
    and each obstacle's net force on the box (an obstacle striking the carried
    box is a disturbance of the world, not an avoidance the arm could make)."""
    s = mjcf.sensor
    mjcf.add(s, "contact", name="c_pad_box", geom1=ee_pad_geom, body2=BOX_BODY,
             data="found force", reduce="netforce")
    mjcf.add(s, "contact", name="c_hand_box", body1=hands_body, body2=BOX_BODY,
             data="found force", reduce="netforce")
    mjcf.add(s, "contact", name="c_floor_box", geom1=FLOOR_GEOM, body2=BOX_BODY, data="found")
    if stand:
        mjcf.add(s, "contact", name="c_stand_box", geom1=STAND_GEOM, body2=BOX_BODY,
                 data="found")
    for name in obstacles:
        mjcf.add(s, "contact", name=f"c_robot_{name}", subtree1=robot_root,
                 body2=f"obstacle/{name}", data="found")
        mjcf.add(s, "contact", name=f"{BOX_SENSOR}{name}", body1=f"obstacle/{name}",
                 body2=BOX_BODY, data="found force", reduce="netforce")


class ContactScan:
    """Reads the contact sensors of :func:`add_contact_sensors` (no Python loop
    over contacts), and lists robot-obstacle contact pairs when there are some."""

    def __init__(self, model: mujoco.MjModel, pad_body: int, u: np.ndarray) -> None:
        import mujoco

        self.m = model
        self.kind = model.geom_contype.astype(np.int64)

        def adr(name: str) -> int | None:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
            return int(model.sensor_adr[i]) if i >= 0 else None

        self.a_pad, self.a_hand = adr("c_pad_box"), adr("c_hand_box")
        self.a_floor, self.a_stand = adr("c_floor_box"), adr("c_stand_box")
        self.a_obst = [a for a in (adr(model.sensor(i).name) for i in range(model.nsensor)
                                   if model.sensor(i).name.startswith("c_robot_"))
                       if a is not None]
        #: (obstacle name, sensor address) of each obstacle's contact with the box
        self.a_box = [(model.sensor(i).name[len(BOX_SENSOR):], int(model.sensor_adr[i]))
                      for i in range(model.nsensor)
                      if model.sensor(i).name.startswith(BOX_SENSOR)]
        self.pad_body = pad_body
        self.u = np.asarray(u, float)

    def scan(self, d: mujoco.MjData) -> ContactSums:
        sd = d.sensordata
        n = d.xmat[self.pad_body][[2, 5, 8]]             # pad normal (world)
        out = ContactSums()
        out.pad = abs(float(sd[self.a_pad + 1:self.a_pad + 4] @ n))
        out.hand = abs(float(sd[self.a_hand + 1:self.a_hand + 4] @ self.u))
        out.floor = sd[self.a_floor] > 0
        out.support = out.floor or (self.a_stand is not None and sd[self.a_stand] > 0)
        out.robot_obstacle = any(sd[a] > 0 for a in self.a_obst)
        for name, a in self.a_box:
            if sd[a] > 0:
                out.box_obstacle[name] = float(np.linalg.norm(sd[a + 1:a + 4]))
        return out

    def robot_obstacle_pairs(self, d: mujoco.MjData) -> list[tuple[int, int]]:
        """(robot geom, obstacle geom) of every robot-obstacle contact now."""
        n = int(d.ncon)
        if n == 0:
            return []
        g = d.contact.geom[:n]
        k1, k2 = self.kind[g[:, 0]], self.kind[g[:, 1]]
        out = []
        for (a, b), ka, kb in zip(g, k1, k2, strict=True):
            if ka == OBSTACLE and kb in (ROBOT, PAD):
                out.append((int(b), int(a)))
            elif kb == OBSTACLE and ka in (ROBOT, PAD):
                out.append((int(a), int(b)))
        return out


class BoxMonitor:
    """Records grasp, lift, slip, drop and crush events (see :mod:`wbc.world.events`)."""

    GRASP_FORCE = 1.0          #: N on both faces ...
    GRASP_TIME = 0.05          #: s ... continuously: grasped (filters contact chatter)
    LOST_FORCE = 0.2           #: N: the pad no longer touches the box
    LOST_TIME = 0.1            #: s without the pad: lost
    LIFT_TIME = 0.05           #: s without support while grasped: lifted

    def __init__(self, model: mujoco.MjModel, cfg: BoxConfig, log: EventLog,
                 floor_z: float) -> None:
        import mujoco

        self.cfg, self.log = cfg, log
        self.box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BOX_BODY)
        from wbc.world.sensors import PAD_BODY

        self.pad = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAD_BODY)
        self.floor_z = floor_z
        self.anchor: np.ndarray | None = None        # box centre in the pad frame at grasp
        self.slip_anchor: np.ndarray | None = None
        self.grasped = False
        self.lifted = False
        self.dropped = False
        self.crushing = False
        self.peak = 0.0
        self._t_unsupported: float | None = None
        self._t_lost: float | None = None
        self._t_both: float | None = None
        self.slip = 0.0                              #: m, box motion on the pad since grasp
        self.sums = ContactSums()

    def box_in_pad(self, d: mujoco.MjData) -> np.ndarray:
        R = d.xmat[self.pad].reshape(3, 3)
        return R.T @ (d.xpos[self.box] - d.xpos[self.pad])

    def update(self, t: float, d: mujoco.MjData, sums: ContactSums) -> None:
        """Update from the contacts ``sums`` of the data at time ``t`` (s)."""
        self.sums = sums
        cfg, log = self.cfg, self.log
        rel = self.box_in_pad(d)
        both = sums.pad > self.GRASP_FORCE and sums.hand > self.GRASP_FORCE
        self._t_both = (self._t_both if self._t_both is not None else t) if both else None
        if self.anchor is None and both and t - self._t_both >= self.GRASP_TIME:
            self.anchor = rel.copy()
            self.slip_anchor = rel.copy()
            self.grasped, self.lifted, self.dropped = True, False, False
            log.add(t, "grasp", pad_force=sums.pad, hand_force=sums.hand)
        if self.anchor is not None:
            self.slip = float(np.linalg.norm((rel - self.anchor)[:2]))
            if np.linalg.norm((rel - self.slip_anchor)[:2]) > cfg.slip_distance:
                log.add(t, "slip", distance=self.slip, pad_force=sums.pad, hand_force=sums.hand)
                self.slip_anchor = rel.copy()
            if not sums.support:
                self._t_unsupported = self._t_unsupported if self._t_unsupported is not None \
                    else t
                if not self.lifted and t - self._t_unsupported >= self.LIFT_TIME:
                    self.lifted = True
                    log.add(t, "lift", pad_force=sums.pad, hand_force=sums.hand)
            else:
                self._t_unsupported = None
            if sums.pad < self.LOST_FORCE:
                self._t_lost = self._t_lost if self._t_lost is not None else t
            else:
                self._t_lost = None
            lost = self._t_lost is not None and t - self._t_lost >= self.LOST_TIME
            reason = None
            if self.slip > cfg.drop_distance:
                reason = "slipped off"
            elif sums.floor:
                reason = "hit the floor"
            elif lost and not sums.support:
                reason = "lost the pad"
            elif lost and sums.support:
                log.add(t, "release")
                self._reset()
            if reason is not None:
                log.add(t, "drop", reason=reason, distance=self.slip, pad_force=sums.pad,
                        hand_force=sums.hand)
                self.dropped = True
                self._reset()
        elif sums.floor and not self.dropped and self.lifted:
            log.add(t, "drop", reason="hit the floor")
            self.dropped = True
        f = max(sums.pad, sums.hand)
        if not self.crushing and f > cfg.crush_force:
            self.crushing, self.peak = True, f
            log.add(t, "crush", force=f)
        elif self.crushing:
            self.peak = max(self.peak, f)
            if f < 0.9 * cfg.crush_force:
                self.crushing = False
                log.add(t, "crush_end", peak=self.peak)

    def _reset(self) -> None:
        self.anchor = self.slip_anchor = None
        self.grasped = False
        self._t_unsupported = self._t_lost = None
