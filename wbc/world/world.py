"""The World: Baxter, box, partner, F/T sensor, obstacles and depth camera in MuJoCo.

NOTES.md section 5 (the experiment): the method must be proved on a world the
controller does not own.  A :class:`World` is built from a scenario
(:mod:`wbc.world.scenario`) and offers two faces:

- :attr:`World.robot` -- a :class:`SimRobot`, the **controller's only view**: it
  implements :class:`wbc.interface.RobotInterface` (joint state, F/T samples,
  depth frames, the clock, joint position commands) and nothing more;
- :attr:`World.truth` -- a :class:`GroundTruth`, for **evaluation only**: events
  (grasp, lift, slip, drop, crush, collision), true squeeze forces, the
  partner's push, exact robot-obstacle distances, poses, a 50 Hz history.

Time advances only through ``world.robot.clock.sleep_until(t)`` (or
:meth:`World.step_until`): MuJoCo integrates with ``physics.timestep`` (2 ms);
every ``1/actor_rate`` s (4 ms) the partner, the obstacles, the servo set-points
and the event monitor are updated; the F/T sensor is sampled at its rate
(50 Hz) and the camera exposes at its own (30 Hz).  Commands take effect after
the servo's transport delay.

Frames: world = the robot's URDF root (Baxter: x forward, y left, z up).
Units: SI.  Example::

    world = World("scenarios/default.yaml")
    robot = world.robot
    t = 0.0
    while t < 2.0:
        js = robot.joint_state()
        robot.command(js.q, None)
        t += 0.01
        robot.clock.sleep_until(t)
    print(world.truth.events)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbc.errors import ConfigError
from wbc.interface import DepthFrame, JointState, WrenchSample
from wbc.robot.capsules import ClosestPair
from wbc.robot.model import RobotModel, load_robot
from wbc.world.box import (
    BOX_BODY,
    BoxMonitor,
    ContactScan,
    add_box,
    add_contact_sensors,
    add_floor,
    add_stand,
    set_grip_contacts,
    slip_threshold,
)
from wbc.world.camera import DepthCamera, add_camera
from wbc.world.events import EventLog
from wbc.world.mjcf import Mjcf, add_robot
from wbc.world.obstacles import DistanceOracle, ObstacleDistance, Obstacles, add_obstacles
from wbc.world.partner import Partner, PartnerFrame, Person, add_partner, palm_spread
from wbc.world.scenario import Scenario, default_scenario_path, load_scenario
from wbc.world.sensors import PAD_BODY, PAD_GEOM, FTSensor, add_pad
from wbc.world.servo import JointServo, add_servo

#: the pad normal may tilt this much from horizontal for ``placement: at_pad`` (rad)
MAX_PAD_TILT = math.radians(10.0)


def _steps_for(n: int, rate: float, dt: float) -> int:
    """Physics step of the ``n``-th event of a ``rate`` Hz clock (first step at or after)."""
    return int(math.ceil(n / (rate * dt) - 1e-9))


class World:
    """The simulated world of a scenario (see the module docstring).

    ``scenario``: a :class:`Scenario`, a YAML path, or None for
    ``scenarios/default.yaml``.  ``camera``: override ``camera.enabled``.
    ``visual_meshes``: convert and load the robot's visual meshes (default: when
    the camera is on).  ``record``: keep the 50 Hz ground-truth history.
    """

    def __init__(self, scenario: Scenario | str | Path | None = None, *,
                 camera: bool | None = None, visual_meshes: bool | None = None,
                 record: bool = True) -> None:
        import mujoco

        if scenario is None:
            scenario = default_scenario_path()
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.scenario = sc
        cam_on = sc.camera.enabled if camera is None else camera
        meshes = cam_on if visual_meshes is None else visual_meshes
        self.robot_model: RobotModel = load_robot(sc.robot_path())
        rm = self.robot_model
        self.q0 = self._initial_q()
        ph = sc.physics
        self.dt = ph.timestep

        # ------------------------------------------------------------ the model
        mjcf = Mjcf(sc.name)
        mjcf.option.attrib.update({
            "timestep": repr(ph.timestep), "integrator": ph.integrator, "cone": ph.cone,
            "impratio": repr(ph.impratio), "solver": ph.solver,
            "iterations": str(ph.iterations), "tolerance": repr(ph.tolerance),
            "noslip_iterations": str(ph.noslip_iterations),
            "gravity": " ".join(repr(float(g)) for g in ph.gravity)})
        self.parts = add_robot(mjcf, rm, visual_meshes=meshes)
        add_servo(mjcf, self.parts, sc.robot.servo, sc.source)
        add_pad(mjcf, self.parts.ee_body, sc.robot.pad, sc.robot.servo.gravity_compensation)
        center, yaw = self._box_placement()
        self.box_center0, self.box_yaw0 = center, yaw
        add_floor(mjcf, sc.floor_z)
        add_box(mjcf, sc.box, ph.contact, center, yaw)
        if sc.box.support:
            add_stand(mjcf, sc.box, center, yaw, sc.floor_z, ph.contact)
        u = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        R = np.column_stack([u, np.cross([0.0, 0.0, 1.0], u), [0.0, 0.0, 1.0]])
        self.partner_frame = PartnerFrame(R, center + 0.5 * sc.box.size[0] * u)
        self.person = Person.sample(sc.partner.seed, sc.partner.params, sc.partner.ideal)
        self._partner_names = add_partner(mjcf, self.partner_frame, self.person,
                                          sc.box.size[1], sc.partner.standoff)
        set_grip_contacts(mjcf, [PAD_GEOM, *self._partner_names["geoms"]], sc.box, ph.contact)
        add_obstacles(mjcf, sc.obstacles)
        add_contact_sensors(mjcf, "ee_pad", "partner_hands", sc.box.support,
                            [o.name for o in sc.obstacles], self.parts.links[0])
        if cam_on:
            add_camera(mjcf, sc.camera)
        mjcf.add(mjcf.worldbody, "light", name="sun", pos=[1.0, -1.0, 3.0], dir=[-0.3, 0.3, -1],
                 directional=True)
        self.mjcf = mjcf
        self.model = mjcf.compile()
        self.data = mujoco.MjData(self.model)
        m, d = self.model, self.data

        # --------------------------------------------------------- run-time parts
        self.servo = JointServo(m, d, self.parts, sc.robot.servo, rm, ph.timestep,
                                sc.robot.position_noise, sc.robot.velocity_noise,
                                np.random.default_rng([sc.seed, 1]))
        self.servo.set_state(self.q0)
        self._actor_every = max(1, int(round(1.0 / (ph.actor_rate * ph.timestep))))
        g = float(np.linalg.norm(ph.gravity))
        self.partner = Partner(self.person, sc.partner, sc.carry, self.partner_frame,
                               sc.box.mass, sc.box.friction, g, self._actor_every * ph.timestep,
                               sc.partner.seed, palm_spread(sc.box.size[1]))
        self._partner_act = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
                                      for a in self._partner_names["actuators"]])
        self._partner_q = np.array([m.jnt_qposadr[mujoco.mj_name2id(
            m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in self._partner_names["joints"]])
        d.qpos[self._partner_q[0]] = self.partner.initial_offset()
        d.ctrl[self._partner_act] = self.partner.eq
        self.obstacles = Obstacles(m, d, sc.obstacles)
        self.obstacles.update(0.0)
        self.ft = FTSensor(m, d, sc.ft_sensor, self.parts.ee_body, np.random.default_rng(
            [sc.seed, 2]))
        self.camera = DepthCamera(m, sc.camera, np.random.default_rng([sc.seed, 3])) \
            if cam_on else None
        self.events = EventLog()
        self.monitor = BoxMonitor(m, sc.box, self.events, sc.floor_z)
        self._box_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BOX_BODY)
        self._pad_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, PAD_BODY)
        self._hands_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "partner_hands")
        self.contacts = ContactScan(m, self._pad_body, u)
        frame_ids = {link: rm.model.getFrameId(link) for link in rm.config.collision}
        self.distances = DistanceOracle(m, d, self.parts, self.obstacles, frame_ids)
        self._geom_link = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, gname): link
                           for gname, link in self.parts.capsule_geoms}
        self._geom_link[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ee_pad")] = PAD_BODY
        self._geom_obstacle = dict(zip(self.obstacles.geoms, self.obstacles.names, strict=True))
        self._collisions: set[tuple[str, str]] = set()
        self.slip_threshold = slip_threshold(sc.box.mass, sc.box.friction, g)

        # ----------------------------------------------------------- the clock
        self._k = 0
        self._fwd_k = -1
        self._next_actor = 0
        self._ft_n = 0
        self._next_ft = 0
        #: physics steps averaged into each F/T sample (FTSensorConfig.averaging)
        self._ft_window = max(1, int(round(sc.ft_sensor.averaging / self.dt)))
        self._cam_n = 0
        self._next_cam = 0
        self.record = record
        self._hist: dict[str, list] = {k: [] for k in HISTORY_KEYS}
        mujoco.mj_forward(m, d)
        self._fwd_k = 0
        self.robot = SimRobot(self)
        self.truth = GroundTruth(self)
        self.physics_time = 0.0      #: s of wall time spent in mj_step (for the bench)
        self.step_until(0.0)         # the t = 0 services: first F/T sample, first frame

    # ------------------------------------------------------------------ setup
    def _initial_q(self) -> np.ndarray:
        rm, sc = self.robot_model, self.scenario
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

    def _box_placement(self) -> tuple[np.ndarray, float]:
        sc, rm = self.scenario, self.robot_model
        if sc.box.placement != "at_pad":
            p = sc.box.placement
            return np.asarray(p.pos, float), float(p.yaw)
        rm.update(self.q0)
        M = rm.ee_pose()
        n = M.rotation[:, 2]
        if abs(n[2]) > math.sin(MAX_PAD_TILT):
            raise sc.error(f"box.placement 'at_pad' needs the pad normal (EE z axis) within "
                           f"{math.degrees(MAX_PAD_TILT):.0f} deg of horizontal at q0; it is "
                           f"{math.degrees(math.asin(abs(n[2]))):.1f} deg", "robot.q0",
                           dict(zip(rm.joint_names, np.round(self.q0, 4).tolist(), strict=True)))
        face = M.translation + n * sc.robot.pad.size[2]
        nh = np.array([n[0], n[1], 0.0]) / math.hypot(n[0], n[1])
        center = face + nh * sc.box.size[0] / 2
        return center, math.atan2(nh[1], nh[0])

    # ------------------------------------------------------------------- time
    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self._k * self.dt

    @property
    def step_index(self) -> int:
        return self._k

    def step_until(self, t: float) -> None:
        """Integrate up to time ``t`` (s), running every service on its clock."""
        import time

        import mujoco

        k_end = int(round(t / self.dt))
        m, d = self.model, self.data
        while True:
            k = self._k
            rel = self.servo.next_release()
            if rel is not None and rel <= k:
                self.servo.release(k, k * self.dt)
            if k >= self._next_actor:
                self._actor(k)
                self._next_actor += self._actor_every
            if k >= self._next_ft:
                self._sample_ft(k)
                self._ft_n += 1
                self._next_ft = _steps_for(self._ft_n, self.scenario.ft_sensor.rate, self.dt)
            if self.camera is not None and k >= self._next_cam:
                self.obstacles.update(k * self.dt)
                self.camera.expose(k * self.dt, d)
                self._cam_n += 1
                self._next_cam = _steps_for(self._cam_n, self.scenario.camera.rate, self.dt)
            if k >= k_end:
                break
            # the F/T's anti-aliasing window: its steps one at a time, each state's
            # wrench added after the step that computed it (mj_step's sensors are
            # those of the state it starts from)
            win_start = self._next_ft - self._ft_window + 1
            in_window = win_start <= k < self._next_ft
            nxt = min(self._next_actor, self._next_ft, k_end)
            nxt = k + 1 if in_window else min(nxt, win_start)   # (k < win_start here)
            if self.camera is not None:
                nxt = min(nxt, self._next_cam)
            rel = self.servo.next_release()
            if rel is not None and rel > k:
                nxt = min(nxt, rel)
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, nxt - k)
            self.physics_time += time.perf_counter() - t0
            if in_window:
                self.ft.accumulate()
            self._k = nxt

    def advance(self, dt: float) -> None:
        """Integrate for ``dt`` seconds."""
        self.step_until(self.time + dt)

    def forward(self) -> None:
        """Make MuJoCo's derived quantities (contacts, sensors, poses) current."""
        import mujoco

        if self._fwd_k != self._k:
            mujoco.mj_forward(self.model, self.data)
            self._fwd_k = self._k

    # ---------------------------------------------------------------- services
    def _actor(self, k: int) -> None:
        d = self.data
        t = k * self.dt
        t_data = max(k - 1, 0) * self.dt        # contacts and poses are from the last step
        if self.servo.tick(t):
            self.events.add(t, "command_timeout", silence=t - (self.servo.t_last_command or 0))
        self.obstacles.update(t)
        sums = self.contacts.scan(d)
        was_dropped = self.monitor.dropped
        self.monitor.update(t_data, d, sums)
        if self.monitor.dropped and not was_dropped:
            self.partner.on_drop(t_data)
        self.partner.feel_slip(t, d.xpos[self._box_body], d.xmat[self._box_body],
                               d.xpos[self._hands_body], d.xmat[self._hands_body], sums.hand)
        d.ctrl[self._partner_act] = self.partner.step(t, d.xpos[self._box_body],
                                                      d.actuator_force[self._partner_act])
        if sums.robot_obstacle or self._collisions:
            self._collision_events(t_data)

    def _collision_events(self, t: float) -> None:
        pairs = self.contacts.robot_obstacle_pairs(self.data)
        now = {(self._geom_link.get(a, str(a)), self._geom_obstacle.get(b, str(b)))
               for a, b in pairs}
        for link, obs in sorted(now - self._collisions):
            self.events.add(t, "collision", link=link, obstacle=obs)
        for link, obs in sorted(self._collisions - now):
            self.events.add(t, "collision_end", link=link, obstacle=obs)
        self._collisions = now

    def _sample_ft(self, k: int) -> None:
        self.forward()
        t = k * self.dt
        self.ft.sample(t)
        if self.record:
            self._record(t)

    def _record(self, t: float) -> None:
        h = self._hist
        sums = self.contacts.scan(self.data)
        h["t"].append(t)
        h["pad_force"].append(sums.pad)
        h["hand_force"].append(sums.hand)
        h["intended_force"].append(self.partner.intended_force)
        h["partner_force"].append(self.truth.partner_push().applied)
        h["box_pos"].append(self.data.xpos[self._box_body].copy())
        h["pad_pos"].append(self.data.xpos[self._pad_body].copy())
        h["slip"].append(self.monitor.slip)
        h["min_distance"].append(self.distances.min_distance(1.0) if self.obstacles.names
                                 else np.inf)
        h["q"].append(self.servo.q())

    def close(self) -> None:
        if self.camera is not None:
            self.camera.close()

    def to_xml(self) -> str:
        """The whole world as MJCF (for the MuJoCo viewer: ``python -m mujoco.viewer``)."""
        return self.mjcf.to_xml()


HISTORY_KEYS = ("t", "pad_force", "hand_force", "intended_force", "partner_force", "box_pos",
                "pad_pos", "slip", "min_distance", "q")


# ================================================================ the controller's view
class SimClock:
    """The world's clock: :class:`wbc.interface.Clock`."""

    def __init__(self, world: World) -> None:
        self._world = world

    def now(self) -> float:
        return self._world.time

    def sleep_until(self, t: float) -> None:
        self._world.step_until(t)


class SimRobot:
    """The simulated Baxter as the controller sees it: implements
    :class:`wbc.interface.RobotInterface` and nothing else."""

    def __init__(self, world: World) -> None:
        self._world = world
        self._clock = SimClock(world)
        self._names = tuple(world.servo.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def ft_frame(self) -> str:
        return self._world.ft.frame

    @property
    def clock(self) -> SimClock:
        return self._clock

    def joint_state(self) -> JointState:
        q, dq = self._world.servo.measured()
        return JointState(t=self._world.time, q=q, dq=dq, names=self._names)

    def wrench(self) -> WrenchSample | None:
        return self._world.ft.latest

    def depth_frame(self) -> DepthFrame | None:
        cam = self._world.camera
        return cam.latest(self._world.time) if cam is not None else None

    def command(self, q_target: np.ndarray, dq_ff: np.ndarray | None = None) -> None:
        w = self._world
        w.servo.command(w.step_index, w.time, q_target, dq_ff)


# ============================================================ evaluation-only truth
@dataclass(frozen=True)
class Squeeze:
    """True normal forces on the box (N): from the pad and from the palms."""

    pad: float
    hand: float


@dataclass(frozen=True)
class PartnerPush:
    """The partner's push along the squeeze axis (N, towards the robot): what the
    person means to squeeze with, and the force their arms apply to the hands."""

    intended: float
    applied: float


class GroundTruth:
    """What only the simulator knows, for evaluation (never for the controller)."""

    def __init__(self, world: World) -> None:
        self._w = world

    @property
    def events(self) -> EventLog:
        """Everything that happened (:mod:`wbc.world.events`)."""
        return self._w.events

    @property
    def time(self) -> float:
        return self._w.time

    @property
    def slip_threshold(self) -> float:
        """``m g / (2 mu)`` of the scenario's box (N)."""
        return self._w.slip_threshold

    @property
    def person(self) -> Person:
        """The partner's parameters."""
        return self._w.person

    @property
    def felt_slips(self) -> tuple[float, ...]:
        """When the partner felt the box slip under their palms (s), each one a
        slip reflex: they squeeze harder 60-90 ms later and keep it."""
        return tuple(self._w.partner._slip_times)

    def squeeze(self) -> Squeeze:
        w = self._w
        w.forward()
        s = w.contacts.scan(w.data)
        return Squeeze(s.pad, s.hand)

    def partner_push(self) -> PartnerPush:
        w = self._w
        applied = -float(w.data.actuator_force[w._partner_act[0]])
        return PartnerPush(w.partner.intended_force, applied)

    def true_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """Noise- and bias-free F/T reading now (N, N m; sensor frame)."""
        self._w.forward()
        return self._w.ft.true_wrench()

    def box_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Box centre (m) and rotation matrix, world frame."""
        w = self._w
        w.forward()
        return w.data.xpos[w._box_body].copy(), w.data.xmat[w._box_body].reshape(3, 3).copy()

    def pad_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Pad (= F/T sensor = EE) frame origin (m) and rotation, world frame."""
        w = self._w
        w.forward()
        return w.data.xpos[w._pad_body].copy(), w.data.xmat[w._pad_body].reshape(3, 3).copy()

    def joint_positions(self) -> np.ndarray:
        """True joint angles (rad), no encoder noise."""
        return self._w.servo.q()

    def obstacle_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Obstacle centre (m) and quaternion (w, x, y, z) by name."""
        o, d = self._w.obstacles, self._w.data
        return {n: (d.mocap_pos[k].copy(), d.mocap_quat[k].copy())
                for n, k in zip(o.names, o.mocap, strict=True)}

    def obstacle_distances(self, max_distance: float = 2.0) -> list[ObstacleDistance]:
        """Every robot-capsule/obstacle pair closer than ``max_distance`` (m)."""
        self._w.forward()
        return self._w.distances.all(max_distance)

    def closest_pairs(self, max_distance: float = 2.0) -> list[ClosestPair]:
        """Per link, the closest robot-obstacle pair, as
        :class:`wbc.robot.capsules.ClosestPair` (what perception will produce)."""
        self._w.forward()
        return self._w.distances.closest_pairs(max_distance)

    def min_obstacle_distance(self, max_distance: float = 2.0) -> float:
        self._w.forward()
        return self._w.distances.min_distance(max_distance)

    def true_depth(self) -> np.ndarray:
        """Noise-free depth image of the scene now (m, inf where nothing)."""
        w = self._w
        if w.camera is None:
            raise ConfigError("the world has no camera (camera.enabled is false)")
        w.forward()
        return w.camera.true_depth(w.data)

    def history(self) -> dict[str, np.ndarray]:
        """The 50 Hz record (at the F/T sample times): ``t`` (s), ``pad_force``,
        ``hand_force`` (true normal forces, N), ``intended_force`` (partner, N),
        ``partner_force`` (applied, N), ``box_pos``, ``pad_pos`` (m, world),
        ``slip`` (m), ``min_distance`` (m), ``q`` (rad)."""
        return {k: np.array(v) for k, v in self._w._hist.items()}

