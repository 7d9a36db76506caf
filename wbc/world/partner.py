"""The human partner: a dynamic pair of hands driven by a human-like model.

NOTES.md section 5: the box is "squeezed between the robot's EE and a person's
hands"; Fig. C1a shows that different people make a position-controlled arm
miss the expected squeeze by up to ~10 N, and Fig. C1c that a person pressing
harder or easing off makes the arm yield or close in.  This module models such
a person.

**The hands** are one rigid body (two palms side by side, a box geom each) with
mass, on three slide joints along the *partner frame* P (x = the squeeze axis
``u``, pointing from the robot towards the partner; y = ``z x u``; z = up) and
three hinge joints (the wrists: rotational springs).  The slides are driven by
position actuators, i.e. an **arm impedance** around an equilibrium point
(stiffness ``K`` per axis, damping ``D``; the equilibrium-point view of posture
control, Feldman 1986; Flash 1987).  The body is gravity-compensated (the person
holds their own arms up).  It is a dynamic body, so it carries the box by
friction exactly as the robot's pad does; a mocap body could not.

**The equilibrium point** (P coordinates, m, relative to the hands' place at
the start) is, once the hands are on the box::

    x_eq = R_P^T [ plan(t) + drift(t) ] + ff(t) / K
           + a (follow_u(t) - plan_u(t)) e_u    # along u: partly follow the box
           + delta(t)                           # across u: yield to the felt load
           - (F(t) / K_u) e_u                   # press into the box with force F
           + (share * m_box * g / K_z) e_z      # lift their share of the weight

- ``plan(t)``: the carry displacement (scenario ``carry``) along a minimum-jerk
  profile (Flash & Hogan 1985), started ``reaction_delay`` after the lift cue and
  stretched by the person's own ``pace`` (their duration / the nominal one),
  **bowed** by ``sin(pi s) b`` (``s`` the minimum-jerk phase): hand paths curve
  by a few % of their length (Atkeson & Hollerbach 1985; Flash 1987; Uno,
  Kawato & Suzuki 1989), lateral ones in the horizontal plane, so ``b`` is
  horizontal, across the path, ``path_curvature`` x its length, towards the
  body (off the box) or away from it (:meth:`Partner.bow_vector`); a stiff
  position-controlled arm cannot absorb that, an admittance follows it;
- ``follow_u(t)``: the box's displacement along u seen ``reaction_delay`` ago
  (the person partly follows the robot's lead along the squeeze axis, weight
  ``a = follow_gain``);
- ``delta(t)``: across the squeeze axis (y, z) the person yields to the load they
  feel: ``d delta / dt = -(f(t - reaction_delay) - f_share) / (K follow_time)``,
  with ``f`` their arms' force and ``f_share`` = (0, share m g): they let the
  robot lead the box, and carry their share of its weight (a person who kept to
  their own plan against the robot would shear the box out of the grip);
- ``drift(t)``: slow postural drift, an Ornstein-Uhlenbeck process;
- ``F(t)`` the intended squeeze: ``(1 + grip_margin) m g / (2 mu)`` (a safety
  margin over the slip threshold, Johansson & Westling 1984), ramped in over
  ``grip_rise_time`` at the grasp, drifting by ``force_drift`` with time constant
  ``force_drift_time`` (force drifts without visual feedback, Vaillancourt &
  Russell 2002; Ambike et al. 2015), with signal-dependent low-frequency noise
  (coefficient of variation ``force_noise``; Harris & Wolpert 1998; Slifkin &
  Newell 1999) and physiological tremor (8-12 Hz, ``tremor_amplitude`` of the
  force; Elble & Koller 1990; McAuley & Marsden 2000), plus the scripted
  interference (press harder, then ease off);
- the **slip reflex**: when the box slides on their palms (relative speed above
  1 cm/s, felt under the palms in the hands' frame while they press:
  :meth:`Partner.feel_slip`), the person squeezes harder by ``slip_response``
  of their intended force, ``slip_latency`` later (60-80 ms; Johansson &
  Westling 1987), and keeps the raised grip.

**A person** is a seeded set of the parameters of :data:`PARAMETERS`, drawn
uniformly in the ranges given there (from the literature cited in
``docs/world.md``), any of which a scenario may override.

Units: SI (m, s, N, kg, rad).  Frames: world (URDF root) and P as above.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from wbc.profiles import min_jerk, min_jerk_derivatives

if TYPE_CHECKING:
    from wbc.world.mjcf import Mjcf
    from wbc.world.scenario import CarryConfig, PartnerConfig


class Param(NamedTuple):
    """A partner parameter: sampling ``range`` (the literature's), hard ``bounds``
    (what a scenario may set), ``unit`` and ``source``."""

    range: tuple[float, float]
    bounds: tuple[float, float]
    unit: str
    source: str


#: the parameters of a person (see docs/world.md for the references)
PARAMETERS: dict[str, Param] = {
    "reaction_delay": Param((0.12, 0.25), (0.0, 1.0), "s",
                            "simple reaction time to touch/vision (Welford 1980; Luce 1986)"),
    "pace": Param((0.85, 1.2), (0.2, 5.0), "-",
                  "self-paced movement time varies ~+-15 % between people (assumption)"),
    "stiffness_u": Param((300.0, 1000.0), (1.0, 2.0e4), "N/m",
                         "hand stiffness, two arms, squeezing (Mussa-Ivaldi et al. 1985; "
                         "Perreault et al. 2004)"),
    "stiffness_y": Param((150.0, 500.0), (1.0, 2.0e4), "N/m",
                         "hand stiffness across (Mussa-Ivaldi et al. 1985)"),
    "stiffness_z": Param((250.0, 800.0), (1.0, 2.0e4), "N/m",
                         "hand stiffness, vertical (Mussa-Ivaldi et al. 1985)"),
    "damping": Param((10.0, 40.0), (0.0, 1000.0), "N s/m",
                     "hand viscosity, two arms (Tsuji et al. 1995)"),
    "mass": Param((1.5, 3.0), (0.1, 20.0), "kg",
                  "endpoint inertia of two hands and forearms (Tsuji et al. 1995)"),
    "wrist_stiffness": Param((3.0, 15.0), (0.01, 1000.0), "N m/rad",
                             "rotational stiffness of a two-handed hold (assumption)"),
    "grip_margin": Param((0.3, 1.0), (-0.95, 10.0), "-",
                         "squeeze safety margin over slip (Johansson & Westling 1984)"),
    "force_drift": Param((-0.25, 0.0), (-0.9, 1.0), "-",
                         "force drift without vision (Vaillancourt & Russell 2002; "
                         "Ambike et al. 2015)"),
    "force_drift_time": Param((5.0, 15.0), (0.1, 1000.0), "s", "as force_drift"),
    "position_drift": Param((0.002, 0.008), (0.0, 0.1), "m",
                            "slow postural drift of the hands, OU sigma (assumption)"),
    "position_drift_time": Param((3.0, 10.0), (0.1, 1000.0), "s", "as position_drift"),
    "force_noise": Param((0.01, 0.04), (0.0, 0.5), "-",
                         "force CV, signal-dependent (Harris & Wolpert 1998; "
                         "Slifkin & Newell 1999)"),
    "tremor_amplitude": Param((0.005, 0.02), (0.0, 0.5), "-",
                              "physiological force tremor, RMS fraction (Elble & Koller 1990)"),
    "tremor_frequency": Param((8.0, 12.0), (1.0, 30.0), "Hz",
                              "physiological tremor band (McAuley & Marsden 2000)"),
    "follow_gain": Param((0.2, 0.6), (0.0, 1.0), "-",
                         "how much the person follows the box along the squeeze axis "
                         "(assumption)"),
    "follow_time": Param((0.3, 0.6), (0.05, 10.0), "s",
                         "time constant of yielding to the felt load across the squeeze "
                         "axis (assumption)"),
    "load_share": Param((0.45, 0.55), (0.0, 1.0), "-",
                        "share of the box weight the person lifts (assumption)"),
    "grip_rise_time": Param((0.2, 0.5), (0.01, 5.0), "s",
                            "grip force build-up at grasp (Johansson & Westling 1984)"),
    "slip_response": Param((0.2, 0.5), (0.0, 5.0), "-",
                           "grip force added on a felt slip, fraction of the intended force "
                           "(Johansson & Westling 1987)"),
    "slip_latency": Param((0.06, 0.09), (0.0, 1.0), "s",
                          "latency of the slip-triggered grip response "
                          "(Johansson & Westling 1987)"),
    "path_curvature": Param((0.02, 0.05), (0.0, 0.3), "-",
                            "largest deviation of the hands' path from the straight line, "
                            "fraction of its length (Atkeson & Hollerbach 1985; Flash 1987; "
                            "Uno, Kawato & Suzuki 1989)"),
    "path_bow": Param((-1.0, 1.0), (-1.0, 1.0), "-",
                      "which way the path bows: > 0 towards the body (the hands off the "
                      "box), < 0 away from it, into the box (assumption: either way)"),
}

#: what ``ideal`` sets: a noiseless, drift-free, undelayed person at nominal pace,
#: who lifts half the weight and squeezes exactly as intended (no slip reflex)
IDEAL = {"reaction_delay": 0.0, "pace": 1.0, "force_drift": 0.0, "position_drift": 0.0,
         "force_noise": 0.0, "tremor_amplitude": 0.0, "follow_gain": 0.0, "load_share": 0.5,
         "follow_time": 0.3, "slip_response": 0.0, "path_curvature": 0.0}


@dataclass(frozen=True)
class Person:
    """A person: one value per entry of :data:`PARAMETERS` (SI units)."""

    reaction_delay: float
    pace: float
    stiffness_u: float
    stiffness_y: float
    stiffness_z: float
    damping: float
    mass: float
    wrist_stiffness: float
    grip_margin: float
    force_drift: float
    force_drift_time: float
    position_drift: float
    position_drift_time: float
    force_noise: float
    tremor_amplitude: float
    tremor_frequency: float
    follow_gain: float
    follow_time: float
    load_share: float
    grip_rise_time: float
    slip_response: float
    slip_latency: float
    path_curvature: float = 0.0
    path_bow: float = 1.0

    @classmethod
    def sample(cls, seed: int, overrides: dict[str, float] | None = None,
               ideal: bool = False) -> Person:
        """Draw a person: each parameter uniform in its range, from ``seed``;
        then ``IDEAL`` (if ``ideal``), then ``overrides``."""
        rng = np.random.default_rng([seed, 0x5EED])
        vals = {f.name: float(rng.uniform(*PARAMETERS[f.name].range)) for f in fields(cls)}
        if ideal:
            vals.update(IDEAL)
        vals.update(overrides or {})
        return cls(**vals)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


class CarryPath:
    """The carry displacement (m, world) as a function of a phase in [0, 1]:
    piecewise linear through ``waypoints`` to ``displacement``, by arc length."""

    def __init__(self, displacement: np.ndarray, waypoints: list[np.ndarray]) -> None:
        pts = [np.zeros(3), *[np.asarray(w, float) for w in waypoints],
               np.asarray(displacement, float)]
        self.points = np.array(pts)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])

    def at(self, phase: float) -> np.ndarray:
        return self.at_with_tangent(phase)[0]

    def at_with_tangent(self, phase: float) -> tuple[np.ndarray, np.ndarray]:
        """Point and derivative with respect to the phase (m per unit phase)."""
        if self.length <= 0.0:
            return self.points[-1].copy(), np.zeros(3)
        s = min(max(phase, 0.0), 1.0) * self.length
        i = int(np.searchsorted(self.cum, s, side="right") - 1)
        i = min(max(i, 0), len(self.points) - 2)
        seg = self.cum[i + 1] - self.cum[i]
        w = 0.0 if seg <= 0 else (s - self.cum[i]) / seg
        d = self.points[i + 1] - self.points[i]
        tangent = d / seg * self.length if seg > 0 else np.zeros(3)
        return self.points[i] + w * d, tangent


class _Normals:
    """Standard normal draws, generated in blocks (one RNG call per 1024 steps)."""

    def __init__(self, rng: np.random.Generator, dim: int, block: int = 1024) -> None:
        self.rng, self.dim, self.block = rng, dim, block
        self._buf = rng.standard_normal((block, dim))
        self._i = 0

    def next(self) -> np.ndarray:
        if self._i >= self.block:
            self._buf = self.rng.standard_normal((self.block, self.dim))
            self._i = 0
        self._i += 1
        return self._buf[self._i - 1]


class _OU:
    """Ornstein-Uhlenbeck process of stationary std ``sigma`` and time constant
    ``tau``, sampled exactly every ``dt``."""

    def __init__(self, sigma: float, tau: float, dt: float, rng: np.random.Generator,
                 dim: int = 1) -> None:
        self.a = math.exp(-dt / tau) if tau > 0 else 0.0
        self.b = sigma * math.sqrt(1.0 - self.a * self.a)
        self.x = np.zeros(dim)
        self._n = _Normals(rng, dim)

    def step(self) -> np.ndarray:
        if self.b > 0.0:
            self.x = self.a * self.x + self.b * self._n.next()
        return self.x


class _SlowDrift:
    """Slow postural drift: an Ornstein-Uhlenbeck process (``sigma``, ``tau``)
    through a first-order lag of time constant ``smoothing`` (s), rescaled by
    ``sqrt((tau + smoothing) / tau)`` so that its stationary standard deviation
    stays ``sigma``.

    The OU process alone has a white-noise rate: its increments over a 2 ms
    step are ``sigma sqrt(2 dt / tau)``, 0.2 mm for 6 mm and 3.5 s, at any step,
    so the hands' equilibrium point jitters at every frequency.  At the grasp,
    before the grip holds the hands to the box, partner 9's walked 1.9 mm in
    40 ms, the hands slid down the box face at up to 17 mm/s and felt it as a
    slip at 0.08 s: a slip reflex, i.e. a 20 % harder squeeze, before the
    carry (docs/world.md section 6).  Postural drift is slow; through the lag
    the drift moves at ``sigma / sqrt(tau * smoothing)`` RMS (1-7 mm/s over
    the parameter ranges at 0.5 s).  It uses the same normal draws as the
    plain process, so nothing else of the person changes; ``smoothing`` 0 is
    the plain process."""

    def __init__(self, sigma: float, tau: float, smoothing: float, dt: float,
                 rng: np.random.Generator, dim: int = 1) -> None:
        self._ou = _OU(sigma, tau, dt, rng, dim)
        self.c = 1.0 - math.exp(-dt / smoothing) if smoothing > 0 else 1.0
        self.scale = math.sqrt((tau + smoothing) / tau) if tau > 0 else 1.0
        self.y = np.zeros(dim)

    def step(self) -> np.ndarray:
        self.y = self.y + self.c * (self._ou.step() - self.y)
        return self.y * self.scale


class _Tremor:
    """Narrow-band noise of unit RMS at ``f`` Hz (bandwidth ~1.5 Hz): a
    second-order resonator driven by white noise, sampled every ``dt``."""

    def __init__(self, f: float, dt: float, rng: np.random.Generator, bw: float = 1.5) -> None:
        r = math.exp(-math.pi * bw * dt)
        w = 2.0 * math.pi * f * dt
        self.c1, self.c2 = 2.0 * r * math.cos(w), -r * r
        # stationary variance of the AR(2) process with unit input variance
        var = (1 + r * r) / ((1 - r * r) * ((1 + r * r) ** 2 - (2 * r * math.cos(w)) ** 2))
        self.gain = 1.0 / math.sqrt(var)
        self.y1 = self.y2 = 0.0
        self._n = _Normals(rng, 1)

    def step(self) -> float:
        y = self.c1 * self.y1 + self.c2 * self.y2 + float(self._n.next()[0])
        self.y2, self.y1 = self.y1, y
        return y * self.gain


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
                standoff: float, wrist_damping: float = 0.5) -> dict[str, list[str]]:
    """Write the hands into ``mjcf`` (a :class:`wbc.world.mjcf.Mjcf`): body
    ``partner_hands`` at ``frame`` (+ ``standoff`` along u), three slides + three
    hinges, three position actuators.  Returns the names it wrote."""
    from wbc.world.mjcf import GROUP_SCENE, HAND, contact_attrs, matrix_to_quat

    hx, hy, hz = PALM_HALF
    hy = min(hy, 0.25 * box_width)
    spread = palm_spread(box_width)
    body = mjcf.add(mjcf.worldbody, "body", name="partner_hands", pos=frame.origin,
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


class Partner:
    """The partner's behaviour, stepped at the world's actor rate (see the module
    docstring).  Reads the box's centre (world, m); writes the three slide
    actuators' equilibrium points (P coordinates, m).  ``palm_spread`` (m): the
    palms' centres are at +-it along the hands' y (:func:`palm_spread`)."""

    def __init__(self, person: Person, cfg: PartnerConfig, carry: CarryConfig,
                 frame: PartnerFrame, box_mass: float, box_friction: float, gravity: float,
                 dt: float, seed: int, palm_spread: float = 0.0) -> None:
        self.p = person
        self.cfg = cfg
        self.carry = carry
        self.frame = frame
        self.dt = dt
        self.g = gravity
        self.box_mass = box_mass
        self.path = CarryPath(np.asarray(carry.displacement), [np.asarray(w) for w in
                                                               carry.waypoints])
        self.bow = self.bow_vector(frame, self.path, person)
        rng = np.random.default_rng([seed, 0xFA11])
        self.slip_threshold = box_mass * gravity / (2.0 * box_friction)
        self.nominal_force = (1.0 + person.grip_margin) * self.slip_threshold
        self._drift = _SlowDrift(person.position_drift, person.position_drift_time,
                                 self.DRIFT_SMOOTHING, dt, rng, 3)
        self._fnoise = _OU(person.force_noise, 0.1, dt, rng, 1)
        self._tremor = _Tremor(person.tremor_frequency, dt, rng)
        n = max(1, int(round(person.reaction_delay / dt)))
        self._box_hist: deque[np.ndarray] = deque(maxlen=n + 1)
        self._force_hist: deque[np.ndarray] = deque(maxlen=n + 1)
        self._palm_on_box: np.ndarray | None = None   # box-frame points under the palms
        self.slip_speed = 0.0            #: m/s, the box's slide on the palms last felt
        self.palm_spread = palm_spread
        self._slip_times: list[float] = []    # felt slips (s), each raises the grip
        self.slips_felt = 0
        self.delta = np.zeros(3)         #: m, yield across the squeeze axis (P frame)
        self._box0: np.ndarray | None = None
        self.t_drop: float | None = None
        self.K = np.array([person.stiffness_u, person.stiffness_y, person.stiffness_z])
        self._RT = np.ascontiguousarray(frame.R.T)
        self.intended_force = 0.0        #: N, the force the person means to squeeze with now
        self.eq = np.array([self.initial_offset(), 0.0, 0.0])
        self.plan = np.zeros(3)

    @staticmethod
    def bow_vector(frame: PartnerFrame, path: CarryPath, person: Person) -> np.ndarray:
        """The largest deviation of the hands' path from the straight line (m,
        world), reached half-way: ``path_curvature`` x the path's length, in
        the horizontal plane, across the path's horizontal direction (hand
        paths of lateral arm movements bow in the horizontal plane, towards or
        away from the body; Flash 1987; Uno, Kawato & Suzuki 1989), towards
        the body (along u, which points from the robot to the partner: off the
        box) for ``path_bow`` > 0."""
        if person.path_curvature <= 0 or path.length <= 0:
            return np.zeros(3)
        u = np.asarray(frame.R[:, 0], float)
        d = path.points[-1] - path.points[0]
        h = np.array([d[0], d[1], 0.0])
        n = np.array([-h[1], h[0], 0.0])
        if np.linalg.norm(n) < 1e-9 * max(np.linalg.norm(d), 1e-12):
            n = np.array([u[0], u[1], 0.0])       # a vertical path: bow along u
        n /= np.linalg.norm(n)
        if n @ u < 0:
            n = -n
        sign = 1.0 if person.path_bow >= 0 else -1.0
        return sign * person.path_curvature * path.length * n

    @property
    def approach_time(self) -> float:
        return 0.4 if self.cfg.standoff > 0 and self.cfg.grasp_time > 0 else 0.0

    def initial_offset(self) -> float:
        """Initial slide position along u (m): at the standoff if the grasp is later."""
        return self.cfg.standoff if self.cfg.grasp_time > 0 else 0.0

    def interference(self, t: float) -> float:
        """The scripted change of intended squeeze at ``t`` (N)."""
        out = 0.0
        for it in self.cfg.interference:
            a = (t - it.start) / it.rise
            b = (t - it.start - it.rise - it.hold) / it.rise
            out += it.delta * (min_jerk(a) - min_jerk(b))
        return out

    def on_drop(self, t: float) -> None:
        """The box fell: the person lets go (after their reaction delay)."""
        if self.t_drop is None:
            self.t_drop = t

    SLIP_SPEED = 0.01         #: m/s of the box on the palms felt as a slip
    SLIP_REFRACTORY = 0.3     #: s between two slip responses
    SLIP_RISE = 0.1           #: s, rise time of the slip response
    MAX_SLIP_RESPONSES = 3
    #: s, the lag that keeps the postural drift slow (:class:`_SlowDrift`)
    DRIFT_SMOOTHING = 0.5
    PRESS_FORCE = 1.0         #: N of the palms on the box: below it nothing slides *on* them

    def palm_points(self) -> np.ndarray:
        """The palms' contact centres (2 x 3, m) in the hands' frame: the middle
        of each palm's face on the box (see :func:`add_partner`)."""
        return np.array([[0.0, s * self.palm_spread, 0.0] for s in (1.0, -1.0)])

    def feel_slip(self, t: float, box_pos: np.ndarray, box_rot: np.ndarray,
                  hand_pos: np.ndarray, hand_rot: np.ndarray, press: float) -> float:
        """Feel the box sliding on the palms; returns the slip speed (m/s).

        What the skin feels is the box's surface moving *under the palms*: for
        each palm centre, the box's material point that was under it at the
        last step, seen now in the hands' frame; its displacement across the
        palm's normal (the hands' y, z) over the step is the slip speed.  A box
        that moves or turns rigidly with the hands reads zero however fast it
        turns.  Only while the palms press on the box (``press``, their normal
        force, N, at least :attr:`PRESS_FORCE`): a box that the palms barely
        touch does not slide *on* them.  (The earlier model took the box centre
        in the fixed partner frame, so a box turning with the hands at
        0.1 rad/s read 10 mm/s, the slip threshold; docs/world.md.)

        ``box_pos``/``hand_pos`` (m) and ``box_rot``/``hand_rot`` (3x3, columns
        the body axes) are world poses of the box and the hands' bodies."""
        Rb = np.asarray(box_rot, float).reshape(3, 3)
        Rh = np.asarray(hand_rot, float).reshape(3, 3)
        pb, ph = np.asarray(box_pos, float), np.asarray(hand_pos, float)
        palms = self.palm_points()
        speed = 0.0
        prev = self._palm_on_box
        if prev is not None and self.dt > 0:
            # the box points that were under the palms, in the hands' frame now
            seen = (Rh.T @ (pb[:, None] + Rb @ prev.T - ph[:, None])).T
            v = (seen - palms) / self.dt
            speed = float(np.max(np.hypot(v[:, 1], v[:, 2])))
        # the box points under the palms now (box frame), for the next step
        self._palm_on_box = (Rb.T @ (ph[:, None] + Rh @ palms.T - pb[:, None])).T
        self.slip_speed = speed
        if (prev is not None and self.intended_force > 0 and self.t_drop is None
                and press >= self.PRESS_FORCE and speed > self.SLIP_SPEED
                and len(self._slip_times) < self.MAX_SLIP_RESPONSES
                and (not self._slip_times or t - self._slip_times[-1] > self.SLIP_REFRACTORY)):
            self._slip_times.append(t)
            self.slips_felt += 1
        return speed

    def step(self, t: float, box_pos: np.ndarray, arm_force: np.ndarray) -> np.ndarray:
        """Advance to time ``t`` (s) given the box centre (world, m) and the force
        the person's arms apply to the hands (P frame, N); returns the equilibrium
        point (P coordinates, m) for the slide actuators."""
        p = self.p
        box_pos = np.array(box_pos, dtype=float)       # a copy: MuJoCo's arrays change
        if self._box0 is None:
            self._box0 = box_pos
        self._box_hist.append(box_pos)
        self._force_hist.append(np.array(arm_force, dtype=float))
        t_g = self.cfg.grasp_time
        t_app = self.approach_time
        if t < t_g:
            self.eq = np.array([self.initial_offset(), 0.0, 0.0])
            self.intended_force = 0.0
            return self.eq
        # hands onto the box, then the grip builds up
        standoff = self.initial_offset() * (1.0 - min_jerk((t - t_g) / t_app)) if t_app else 0.0
        ramp = min_jerk((t - t_g - t_app) / p.grip_rise_time)
        t_held = t - t_g - t_app
        drift_f = p.force_drift * (1.0 - math.exp(-max(t_held, 0.0) / p.force_drift_time))
        F0 = self.nominal_force * (1.0 + drift_f)
        for ts in self._slip_times:           # the slip reflex: squeeze harder, keep it
            F0 += p.slip_response * self.nominal_force * \
                min_jerk((t - ts - p.slip_latency) / self.SLIP_RISE)
        noise = float(self._fnoise.step()[0]) if p.force_noise > 0 else 0.0
        tremor = p.tremor_amplitude * self._tremor.step() if p.tremor_amplitude > 0 else 0.0
        F = ramp * F0 * (1.0 + noise + tremor) + self.interference(t)
        # the carry: own plan, own pace, after the reaction delay
        t0 = self.carry.start_time + p.reaction_delay
        T = self.carry.duration * p.pace
        tau = (t - t0) / T
        if tau <= 0.0:
            plan, ff = self.path.points[0], None
        elif tau >= 1.0:
            plan, ff = self.path.points[-1], None
        else:
            ph = min_jerk(tau)
            plan, tangent = self.path.at_with_tangent(ph)
            # the path bows (sin(pi ph)): hand paths are not quite straight
            plan = plan + math.sin(math.pi * ph) * self.bow
            tangent = tangent + math.pi * math.cos(math.pi * ph) * self.bow
            d1, d2 = min_jerk_derivatives(tau)
            # the person drives their own planned motion (feed-forward of the
            # impedance's damping and the arm's inertia), as people do when they move
            ff = tangent * (p.damping * d1 / T + p.mass * d2 / (T * T))
        world = plan
        if ramp > 0 and p.position_drift > 0:
            world = world + self._drift.step()
        self.plan = world                 #: m, the displacement the person means to move by
        lift = p.load_share * self.box_mass * self.g * min_jerk((t - t0) / 0.3)
        if self.t_drop is not None:
            let_go = min_jerk((t - self.t_drop - p.reaction_delay) / 0.3)
            F *= 1.0 - let_go
            lift *= 1.0 - let_go
            standoff += 0.05 * let_go
        self.intended_force = max(F, 0.0)
        eq = self._RT @ world
        if ff is not None:
            eq += (self._RT @ ff) / self.K
        a = p.follow_gain
        if a > 0.0:
            eq[0] += a * (float(self._RT[0] @ (self._box_hist[0] - self._box0)) - eq[0])
        if ramp > 0 and self.t_drop is None:
            # yield to the load felt reaction_delay ago (across the squeeze axis)
            f = self._force_hist[0]
            err_y = f[1]
            err_z = f[2] - lift
            k = self.dt / p.follow_time
            self.delta[1] = min(max(self.delta[1] - k * err_y / self.K[1], -0.2), 0.2)
            self.delta[2] = min(max(self.delta[2] - k * err_z / self.K[2], -0.2), 0.2)
        eq[1] += self.delta[1]
        eq[2] += self.delta[2]
        eq[0] += standoff - self.intended_force / self.K[0]
        eq[2] += lift / self.K[2]
        self.eq = eq
        return eq
