"""Schema of a scenario file (``scenarios/*.yaml``), on the strict base of :mod:`wbc.config.base`.

A scenario says everything the world needs (NOTES.md section 5, the experiment):
the robot and its servo, the box, the partner (a seed, or explicit parameters),
the carry path and its cue, obstacle paths, the depth camera, the F/T sensor, the
duration and the physics settings.  Every field has an SI unit, given in its
description; every default is the built-in default world.  Unknown keys, NaN,
inf and booleans for numbers are refused (:class:`wbc.config.base.Strict`), and
so is every cross-field mistake the schema can see (a lift cue after the end,
an interval that ends before it starts, a camera looking along its up vector,
...) and every value no carry has, which would overflow the world's geometry
(positions beyond :data:`WORLD_EXTENT`, a box side over 2 m, gravity over 10 g,
...: docs/world.md section 10 lists the bounds).  A bad file gives a
:class:`wbc.errors.ConfigError` naming the file, the field (dotted path) and the
offending value (:func:`wbc.config.loader.load_model`).  What only the built
world can check (the robot file, ``robot.q0`` against its joint limits, the box
at the pad above the floor) is checked when :class:`wbc.world.world.World`
builds it, with the same kind of error.

Frames: the world frame is the robot's URDF root (Baxter: x forward, y left,
z up, origin at the torso base, the floor at ``floor_z``).  The *box frame* has
its x axis along the squeeze axis (from the robot's pad towards the partner),
z up; ``box.size`` is given in it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, Field, field_validator, model_validator

from wbc.config.base import FieldError, Strict
from wbc.config.faults import Fault
from wbc.config.loader import load_model
from wbc.config.person import PARAMETERS as PERSON_PARAMETERS
from wbc.errors import ConfigError

Vec3 = tuple[float, float, float]
Pos = Annotated[float, Field(gt=0.0)]
NonNeg = Annotated[float, Field(ge=0.0)]
Seed = Annotated[int, Field(ge=0)]

#: the scene fits in a cube of +-WORLD_EXTENT m about the robot's root: a
#: position or a displacement beyond it is a mistake (and overflows the geometry)
WORLD_EXTENT = 100.0
Coord = Annotated[float, Field(ge=-WORLD_EXTENT, le=WORLD_EXTENT)]
Point = tuple[Coord, Coord, Coord]
#: an angle of at most a turn either way (rad)
Angle = Annotated[float, Field(ge=-2.0 * math.pi, le=2.0 * math.pi)]
#: gravity, per axis: at most 10 g (m/s^2)
Accel = Annotated[float, Field(ge=-100.0, le=100.0)]
#: a colour channel
Channel = Annotated[float, Field(ge=0.0, le=1.0)]
#: MuJoCo's solref: (time constant s, damping ratio)
Solref = tuple[Annotated[float, Field(gt=0.0, le=1.0)], Annotated[float, Field(gt=0.0, le=100.0)]]


def _intervals(v: list[tuple[float, float]]) -> list[tuple[float, float]]:
    for i, (a, b) in enumerate(v):
        if not b > a:
            raise FieldError(f"an interval [start, end] needs end > start, got [{a}, {b}]",
                             (i,), [a, b])
    return v


#: time intervals ``[start, end]`` (s, end > start): sensor or camera dropouts
Intervals = Annotated[list[tuple[NonNeg, NonNeg]], AfterValidator(_intervals)]

#: the repository root (``robots/``, ``scenarios/`` live there)
REPO_ROOT = Path(__file__).resolve().parents[2]


# -------------------------------------------------------------------------- physics
class ContactConfig(Strict):
    """Contact model of the box with the pad, the hands, the stand and the floor.

    MuJoCo's soft contacts: ``solref = (timeconst s, dampratio)``, ``solimp =
    (dmin, dmax, width m, midpoint, power)``; ``condim`` 4 adds torsional friction
    (``torsional`` m, a patch radius) to the sliding friction of condim 3.
    The defaults are stable at a 2 ms step and let a squeezed box creep by less
    than 1 mm/s at 1.5x its slip threshold (see docs/world.md).  ``solref``
    applies to every contact of the box but two: the pad's and the palms'
    (``grip_solref``: compliant layers, so the squeezed pad never loses the box
    for a step) and the stand's (``support_solref``: the box's cardboard
    bottom, a compliant layer like the pad's, overdamped so the box does not
    chatter on it as it is lifted off), with ``support_friction`` the stand's
    Coulomb friction: 0.35, a cardboard or plastic box on a wooden or laminate
    table (static friction of paper/board on wood 0.3-0.4; TAPPI T 815 inclined-
    plane tests of corrugated board, 0.3-0.5; None: the box's).
    docs/world.md, section 5.
    """

    solref: Solref = (0.02, 1.0)
    solimp: tuple[float, float, Annotated[float, Field(gt=0.0, le=1.0)],
                  Annotated[float, Field(gt=0.0, lt=1.0)],
                  Annotated[float, Field(ge=1.0, le=100.0)]] = (0.95, 0.99, 0.001, 0.5, 2.0)
    condim: Literal[1, 3, 4, 6] = 4
    torsional: Annotated[float, Field(ge=0.0, le=0.1)] = 0.01
    margin: Annotated[float, Field(ge=0.0, le=0.1)] = 0.0
    #: the holding contacts (the robot's pad and the partner's palms on the box):
    #: their own ``solref`` (compliant layers: rubber, skin); None: ``solref``
    grip_solref: Solref | None = (0.04, 1.0)
    #: the box's contact with its stand: its own ``solref`` (the cardboard bottom:
    #: as compliant as the pad's layer, overdamped); None: ``solref``
    support_solref: Solref | None = (0.04, 1.5)
    #: Coulomb friction of the box on its stand (a box on a wooden table); None: the box's
    support_friction: Annotated[float, Field(gt=0.0, le=2.0)] | None = 0.35

    @field_validator("solimp")
    @classmethod
    def _solimp(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if not (0.0 < v[0] < 1.0 and 0.0 < v[1] < 1.0):
            raise ValueError("solimp dmin and dmax must be in (0, 1)")
        return v


class PhysicsConfig(Strict):
    """MuJoCo settings.  ``timestep`` (s); ``actor_rate`` (Hz) is the rate at
    which the partner, the obstacles, the servo set-points and the event monitor
    are updated (a multiple of it should divide 1/timestep)."""

    timestep: float = Field(0.002, gt=0.0, le=0.01)
    integrator: Literal["implicitfast", "implicit", "Euler", "RK4"] = "implicitfast"
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    impratio: float = Field(10.0, ge=1.0, le=1000.0)
    solver: Literal["Newton", "CG", "PGS"] = "Newton"
    iterations: int = Field(50, ge=1, le=1000)
    tolerance: float = Field(1e-8, gt=0.0)
    noslip_iterations: int = Field(0, ge=0, le=1000)
    gravity: tuple[Accel, Accel, Accel] = (0.0, 0.0, -9.81)
    actor_rate: float = Field(250.0, gt=0.0)
    contact: ContactConfig = Field(default_factory=ContactConfig)

    @model_validator(mode="after")
    def _rates(self) -> PhysicsConfig:
        if self.actor_rate * self.timestep > 1.0 + 1e-9:
            raise ValueError(f"actor_rate {self.actor_rate} Hz is faster than the physics "
                             f"(timestep {self.timestep} s)")
        return self


# ---------------------------------------------------------------------------- robot
class ServoConfig(Strict):
    """Joint position servo (Baxter's position mode): per-joint overrides of the
    defaults of :mod:`wbc.world.servo` (keys are controlled joint names)."""

    kp: dict[str, Annotated[float, Field(gt=0.0, le=1e5)]] = Field(
        default_factory=dict, description="stiffness, N m/rad")
    kd: dict[str, Annotated[float, Field(ge=0.0, le=1e4)]] = Field(
        default_factory=dict, description="damping, N m s/rad")
    armature: dict[str, Annotated[float, Field(ge=0.0, le=100.0)]] = Field(
        default_factory=dict, description="rotor inertia, kg m^2")
    gravity_compensation: float = Field(1.0, ge=0.0, le=1.5,
                                        description="fraction of the arm's weight compensated")
    command_delay: float = Field(0.004, ge=0.0, le=0.2, description="transport delay, s")
    command_timeout: float = Field(0.2, gt=0.0, description="hold after this silence, s")
    speed_ratio: float = Field(1.0, gt=0.0, le=1.0,
                               description="set-point speed limit, fraction of the URDF's")


PadLength = Annotated[float, Field(gt=0.0, le=0.5)]


class PadConfig(Strict):
    """The EE pad: a plate at the EE frame; ``size`` (m) along the EE frame's
    x, y and z (z: thickness, along the squeeze axis; each at most 0.5 m);
    ``mass`` (kg)."""

    size: tuple[PadLength, PadLength, PadLength] = (0.10, 0.10, 0.01)
    mass: float = Field(0.05, gt=0.0, le=2.0)


class RobotSection(Strict):
    """The robot: its description file (relative to the scenario file), initial
    joint positions (rad; joints not given start at the reference posture),
    servo, pad and joint-encoder noise (rad, rad/s standard deviations)."""

    description: str = "../robots/baxter.yaml"
    q0: dict[str, float] = Field(default_factory=dict)
    servo: ServoConfig = Field(default_factory=ServoConfig)
    pad: PadConfig = Field(default_factory=PadConfig)
    position_noise: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    velocity_noise: Annotated[float, Field(ge=0.0, le=10.0)] = 0.0


# ------------------------------------------------------------------------------ box
class BoxPose(Strict):
    """A box placement: centre ``pos`` (m, world) and ``yaw`` (rad) of its x axis."""

    pos: Point
    yaw: Angle = 0.0


#: a box two people carry: each side at most 2 m
BoxLength = Annotated[float, Field(gt=0.0, le=2.0)]


class BoxConfig(Strict):
    """The carried box: a free rigid body held only by friction.

    ``size`` (m) along the box frame's x (the squeeze axis), y and z; ``mass``
    (kg); ``friction`` is the Coulomb coefficient of the box with the pad, the
    hands, the stand and the floor.  The slip threshold of the squeeze is about
    ``m g / (2 friction)``.  ``crush_force`` (N): a normal force above it on either
    face is a crush event.  ``placement``: ``at_pad`` puts the box's -x face on
    the pad at the robot's ``q0`` (x along the pad normal), or give a
    :class:`BoxPose`.  ``support``: a stand under the box at the start (its top
    ``support_size`` (fraction of the box footprint) smaller than the box, so the
    pad and hands never touch it).  ``slip_distance``/``drop_distance`` (m):
    relative motion of the box on the pad that counts as a slip / a drop.
    """

    mass: float = Field(1.0, gt=0.0, le=30.0)
    size: tuple[BoxLength, BoxLength, BoxLength] = (0.20, 0.30, 0.20)
    friction: float = Field(0.6, gt=0.0, le=2.0)
    crush_force: float = Field(60.0, gt=0.0)
    placement: Literal["at_pad"] | BoxPose = "at_pad"
    support: bool = True
    support_size: float = Field(0.6, gt=0.0, le=1.0)
    slip_distance: float = Field(0.01, gt=0.0)
    drop_distance: float = Field(0.05, gt=0.0)

    @model_validator(mode="after")
    def _distances(self) -> BoxConfig:
        if self.drop_distance <= self.slip_distance:
            raise ValueError("drop_distance must be larger than slip_distance")
        return self


# ------------------------------------------------------------------- carry, partner
class CarryPlan(Strict):
    """The scenario's ``carry``, the carry the partner knows about: at
    ``start_time`` (s, the "lift" cue) the box is to travel by ``displacement``
    (m, world frame, box centre) through the optional ``waypoints``
    (displacements from the start, m) in ``duration`` (s, at the nominal pace; a
    partner moves at their own pace).  (The carry loop's own settings are
    :class:`wbc.config.carry.CarryConfig`.)"""

    start_time: NonNeg = 1.0
    duration: Pos = 6.0
    displacement: Point = (0.05, 0.25, 0.15)
    waypoints: list[Point] = Field(default_factory=list)


class Interference(Strict):
    """Scripted interference: from ``start`` (s) the partner's intended squeeze
    changes by ``delta`` (N; > 0 presses harder, < 0 eases off) over ``rise`` (s),
    holds for ``hold`` (s), and returns over ``rise``."""

    start: NonNeg
    delta: float = Field(ge=-500.0, le=500.0)
    rise: Pos = 0.5
    hold: NonNeg = 1.0


class PartnerConfig(Strict):
    """The human partner: ``seed`` draws a person (parameter ranges from the
    human-motor-control literature, :data:`wbc.config.person.PARAMETERS`);
    ``params`` overrides any of them.  ``grasp_time`` (s): when the partner puts
    their hands on the box and squeezes (before it they wait ``standoff`` m off
    the face).  ``ideal``: no tremor, noise or drift, no delay, nominal pace (for
    tests)."""

    seed: Seed = 0
    params: dict[str, float] = Field(default_factory=dict)
    grasp_time: NonNeg = 0.0
    standoff: Annotated[float, Field(ge=0.0, le=0.5)] = 0.03
    interference: list[Interference] = Field(default_factory=list)
    ideal: bool = False

    @field_validator("params")
    @classmethod
    def _known(cls, v: dict[str, float]) -> dict[str, float]:
        for k, x in v.items():
            if k not in PERSON_PARAMETERS:
                raise FieldError(f"unknown partner parameter '{k}'; known: "
                                 f"{sorted(PERSON_PARAMETERS)}", (k,), x)
            lo, hi = PERSON_PARAMETERS[k].bounds
            if not lo <= x <= hi:
                raise FieldError(f"partner parameter '{k}' must be in [{lo}, {hi}] "
                                 f"{PERSON_PARAMETERS[k].unit}, got {x!r}", (k,), x)
        return v


# ------------------------------------------------------------------------ obstacles
class Waypoint(Strict):
    """An obstacle waypoint: reached at ``t`` (s), centre ``pos`` (m, world),
    orientation ``rpy`` (rad, URDF convention)."""

    t: NonNeg
    pos: Point
    rpy: tuple[Angle, Angle, Angle] = (0.0, 0.0, 0.0)


class ObstacleConfig(Strict):
    """A moving obstacle on a scripted path (minimum-jerk between waypoints,
    holding before the first and after the last).  ``size`` (m): capsule
    ``[radius, half_length]`` (axis: local z), sphere ``[radius]``, box
    ``[half_x, half_y, half_z]``."""

    name: str = Field(min_length=1)
    shape: Literal["capsule", "sphere", "box"]
    size: list[Annotated[float, Field(gt=0.0, le=10.0)]]
    path: list[Waypoint] = Field(min_length=1)
    rgba: tuple[Channel, Channel, Channel, Channel] = (0.85, 0.65, 0.55, 1.0)

    @model_validator(mode="after")
    def _check(self) -> ObstacleConfig:
        n = {"capsule": 2, "sphere": 1, "box": 3}[self.shape]
        if len(self.size) != n:
            raise ValueError(f"a {self.shape} needs {n} size value(s), got {len(self.size)}")
        ts = [w.t for w in self.path]
        if any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
            raise ValueError(f"path times must increase, got {ts}")
        return self


# ---------------------------------------------------------------------------- camera
class DepthNoise(Strict):
    """Kinect-like depth noise (see :mod:`wbc.world.camera`).  ``axial``:
    ``sigma_z = a + b (z - c)^2`` (m); ``lateral_px``: sigma of the pixel jitter
    at 640 px width (scaled with the width); ``disparity_step``: disparity
    quantisation (px at 640 px width; 0 disables); ``focal_ir`` (px at 640 px
    width) and ``baseline`` (m) of the IR camera-projector pair (for quantisation
    and projector shadows); ``dropout``: probability of a missing pixel;
    ``shadows``: drop pixels the projector cannot see."""

    axial: tuple[Annotated[float, Field(ge=0.0, le=1.0)], Annotated[float, Field(ge=0.0, le=1.0)],
                 Annotated[float, Field(ge=0.0, le=10.0)]] = (0.0012, 0.0019, 0.4)
    lateral_px: Annotated[float, Field(ge=0.0, le=100.0)] = 0.8
    disparity_step: Annotated[float, Field(ge=0.0, le=100.0)] = 0.125
    focal_ir: Annotated[float, Field(gt=0.0, le=1e4)] = 580.0
    baseline: Annotated[float, Field(gt=0.0, le=1.0)] = 0.075
    dropout: float = Field(0.01, ge=0.0, lt=1.0)
    shadows: bool = True


class CameraConfig(Strict):
    """A Kinect-like depth camera at ``pos`` (m, world) looking at ``look_at``:
    ``width`` x ``height`` pixels, vertical field of view ``fovy_deg`` (deg),
    ``rate`` (Hz), valid ``range`` (m), ``latency`` (s) before a frame arrives,
    ``dropouts`` (intervals [s, s] without frames)."""

    enabled: bool = True
    width: int = Field(320, ge=8, le=1920)
    height: int = Field(240, ge=8, le=1080)
    fovy_deg: float = Field(45.0, gt=1.0, lt=170.0)
    rate: float = Field(30.0, gt=0.0, le=500.0)
    range: tuple[Pos, Annotated[float, Field(gt=0.0, le=WORLD_EXTENT)]] = (0.5, 4.0)
    pos: Point = (2.2, -1.6, 0.55)
    look_at: Point = (0.55, -0.45, 0.2)
    up: Point = (0.0, 0.0, 1.0)
    latency: NonNeg = 0.0
    noise: DepthNoise = Field(default_factory=DepthNoise)
    dropouts: Intervals = Field(default_factory=list)

    @model_validator(mode="after")
    def _check(self) -> CameraConfig:
        if not self.range[1] > self.range[0]:
            raise ValueError(f"range must be [near, far] with far > near, got {self.range}")
        d = [b - a for a, b in zip(self.pos, self.look_at, strict=True)]
        n = math.sqrt(sum(x * x for x in d))
        if n < 1e-6:
            raise FieldError("look_at must differ from pos", ("look_at",), list(self.look_at))
        u = self.up
        across = (d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0])
        # |d x up| = |d| |up| sin(angle): up must be a direction, away from d
        if math.sqrt(sum(x * x for x in across)) < 1e-6 * n * math.sqrt(sum(x * x for x in u)) \
                or not any(u):
            raise FieldError(f"up must not be zero nor along the viewing direction (look_at - "
                             f"pos = {[round(x, 6) for x in d]})", ("up",), list(self.up))
        return self


# ------------------------------------------------------------------------- F/T sensor
#: what a wrist F/T sensor can report at all (N, N m)
Force = Annotated[float, Field(ge=-1e3, le=1e3)]
Torque = Annotated[float, Field(ge=-100.0, le=100.0)]


class FTSensorConfig(Strict):
    """The F/T sensor at the EE pad: ``rate`` (Hz); ``averaging`` (s): each
    sample is the mean of the wrench over the last ``averaging`` s before it,
    every physics step counted (the anti-aliasing a strain-gauge F/T does when
    it digitises far faster than it reports; default 0: the wrench at the
    sampling step alone; the scenario files set 0.01, docs/world.md section 7
    says why); white noise standard
    deviations ``force_noise`` (N) and ``torque_noise`` (N m) on each reported
    sample; a constant bias, given (``force_bias`` N, ``torque_bias`` N m) or
    drawn uniformly within +-``bias_range`` from the scenario seed;
    ``dropouts``: intervals [s, s] without new samples."""

    rate: float = Field(50.0, gt=0.0, le=2000.0)
    averaging: NonNeg = 0.0
    force_noise: Annotated[float, Field(ge=0.0, le=100.0)] = 0.1
    torque_noise: Annotated[float, Field(ge=0.0, le=10.0)] = 0.005
    force_bias: tuple[Force, Force, Force] | None = None
    torque_bias: tuple[Torque, Torque, Torque] | None = None
    bias_range: tuple[Annotated[float, Field(ge=0.0, le=1e3)],
                      Annotated[float, Field(ge=0.0, le=100.0)]] = (0.5, 0.02)
    dropouts: Intervals = Field(default_factory=list)

    @model_validator(mode="after")
    def _window(self) -> FTSensorConfig:
        if self.averaging > 1.0 / self.rate:
            raise ValueError(f"averaging = {self.averaging} s is longer than the sample "
                             f"period 1/rate = {1.0 / self.rate:g} s")
        return self


# -------------------------------------------------------------------------- scenario
class Scenario(Strict):
    """A whole scenario: see the module docstring and ``docs/world.md``."""

    name: str = "scenario"
    description: str = ""
    duration: Pos = 10.0
    seed: Seed = 0
    floor_z: Coord = -0.925
    robot: RobotSection = Field(default_factory=RobotSection)
    box: BoxConfig = Field(default_factory=BoxConfig)
    partner: PartnerConfig = Field(default_factory=PartnerConfig)
    carry: CarryPlan = Field(default_factory=CarryPlan)
    obstacles: list[ObstacleConfig] = Field(default_factory=list)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    ft_sensor: FTSensorConfig = Field(default_factory=FTSensorConfig)
    physics: PhysicsConfig = Field(default_factory=PhysicsConfig)
    #: faults injected into the world (:mod:`wbc.config.faults`, :mod:`wbc.world.faults`)
    faults: list[Fault] = Field(default_factory=list)
    #: the scenario file (set by :func:`load_scenario`), for relative paths and errors
    source: Path | None = Field(default=None, exclude=True)

    @model_validator(mode="after")
    def _cross(self) -> Scenario:
        names = [o.name for o in self.obstacles]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"obstacle names must be unique, repeated: {dup}")
        for i, f in enumerate(self.faults):
            name = getattr(f, "obstacle", None)
            if name is not None and name not in names:
                raise FieldError(f"no obstacle of that name in obstacles (known: {names})",
                                 ("faults", i, "obstacle"), name)
        if not self.carry.start_time < self.duration:
            raise FieldError(f"the lift cue must come before the end of the scenario "
                             f"(duration {self.duration:g} s)", ("carry", "start_time"),
                             self.carry.start_time)
        return self

    @property
    def base_dir(self) -> Path:
        return self.source.resolve().parent if self.source else REPO_ROOT / "scenarios"

    def robot_path(self) -> Path:
        """The robot description file, resolved against the scenario's folder."""
        p = Path(self.robot.description)
        p = p if p.is_absolute() else (self.base_dir / p).resolve()
        if not p.is_file():
            raise ConfigError("robot description file not found", file=self.source,
                              field="robot.description", value=self.robot.description)
        return p

    def error(self, message: str, field: str, value: object) -> ConfigError:
        """A ConfigError about this scenario's ``field``."""
        return ConfigError(message, file=self.source, field=field, value=value)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file."""
    path = Path(path)
    sc = load_model(Scenario, path)
    sc.source = path
    return sc


def scenario_from_dict(data: dict, source: str | Path | None = None) -> Scenario:
    """Validate a scenario given as a mapping (``source`` names it in errors and
    anchors relative paths; default: the ``scenarios/`` folder)."""
    sc = load_model(Scenario, data, file=source)
    sc.source = Path(source) if source is not None else None
    return sc


def default_scenario_path() -> Path:
    """``scenarios/default.yaml`` of this repository."""
    return REPO_ROOT / "scenarios" / "default.yaml"
