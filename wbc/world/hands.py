"""The partner's hands in MJCF: one dynamic body of two palms on an arm impedance.

NOTES.md section 5: the box is "squeezed between the robot's EE and a person's
hands".  The hands are one rigid body (two palms side by side, a box geom
each) with mass, on three slide joints along the *partner frame* P
(:class:`PartnerFrame`: x = the squeeze axis ``u``, from the robot towards the
partner; y = ``z x u``; z = up) and three hinge joints (the wrists:
rotational springs).  The slides are driven by position actuators, i.e. an
**arm impedance** around an equilibrium point (stiffness ``K`` per axis,
damping ``D``; Feldman 1986; Flash 1987) that :class:`wbc.world.partner.Partner`
moves.  The body is gravity-compensated (the person holds their own arms up).
It is a dynamic body, so it carries the box by friction exactly as the robot's
pad does; a mocap body could not.  Units: SI.  docs/world.md section 6.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc.world.mjcf import GROUP_SCENE, HAND, Mjcf, contact_attrs, matrix_to_quat
from wbc.world.person import Person

#: the hands' body (MJCF name)
HANDS_BODY = "partner_hands"


@dataclass(frozen=True)
class PartnerFrame:
    """The partner frame P in the world: ``R`` columns (u, y, z), ``origin`` (m):
    the centre of the hands' contact face at the start (the box's +x face)."""

    R: np.ndarray
    origin: np.ndarray


#: palm geometry (m): each palm is a box of these half sizes along P's (x, y, z),
#: the two palms centred at +-PALM_SPREAD of the box width along P's y
PALM_HALF = (0.012, 0.045, 0.06)
PALM_SPREAD = 0.3


def palm_spread(box_width: float) -> float:
    """Distance (m) of each palm's centre from the hands' middle, along P's y."""
    return PALM_SPREAD * box_width


def add_partner(mjcf: Mjcf, frame: PartnerFrame, person: Person, box_width: float,
                wrist_damping: float = 0.5) -> dict[str, list[str]]:
    """Write the hands into ``mjcf``: body :data:`HANDS_BODY` at ``frame``,
    three slides + three hinges, three position actuators (stiffness and
    damping of ``person``).  Returns the names it wrote (``joints``,
    ``actuators``, ``geoms``).  (A later grasp's standoff is the slides'
    initial position, which the world sets.)"""
    hx, hy, hz = PALM_HALF
    hy = min(hy, 0.25 * box_width)
    spread = palm_spread(box_width)
    body = mjcf.add(mjcf.worldbody, "body", name=HANDS_BODY, pos=frame.origin,
                    quat=matrix_to_quat(frame.R), gravcomp=1.0)
    m = person.mass
    # two palms and the forearm masses lumped: a slab's inertia, spread across y
    mjcf.add(body, "inertial", pos=[hx, 0, 0], mass=m,
             diaginertia=[m * (spread ** 2 + hz ** 2) / 3, m * (hx ** 2 + hz ** 2) / 3 + 1e-4,
                          m * (spread ** 2 + hx ** 2) / 3])
    names = {"joints": [], "actuators": [], "geoms": []}
    for axis, nm in zip(np.eye(3), ("u", "y", "z"), strict=True):
        j = f"partner_slide_{nm}"
        mjcf.add(body, "joint", name=j, type="slide", axis=axis)
        names["joints"].append(j)
    for axis, nm in zip(np.eye(3), ("u", "y", "z"), strict=True):
        mjcf.add(body, "joint", name=f"partner_wrist_{nm}", type="hinge", axis=axis,
                 stiffness=person.wrist_stiffness, damping=wrist_damping)
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        g = f"partner_palm_{side}"
        mjcf.add(body, "geom", name=g, type="box", size=[hx, hy, hz], pos=[hx, sgn * spread, 0],
                 rgba=(0.87, 0.72, 0.60, 1.0), group=GROUP_SCENE, **contact_attrs(HAND))
        names["geoms"].append(g)
    K = (person.stiffness_u, person.stiffness_y, person.stiffness_z)
    for j, k in zip(names["joints"], K, strict=True):
        a = f"partner_{j.rsplit('_', 1)[1]}"
        mjcf.add(mjcf.actuator, "position", name=a, joint=j, kp=k, kv=person.damping)
        names["actuators"].append(a)
    return names
