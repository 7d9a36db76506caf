"""The World: Baxter, box, partner, F/T sensor, obstacles and depth camera in MuJoCo.

NOTES.md section 5 (the experiment): the method must be proved on a world the
controller does not own.  A :class:`World` is built from a scenario
(:mod:`wbc.config.scenario`; the MJCF scene: :mod:`wbc.world.scene`) and offers
two faces:

- :attr:`World.robot` -- a :class:`wbc.world.sim_robot.SimRobot`, the
  **controller's only view**: it implements
  :class:`wbc.interface.RobotInterface` (joint state, F/T samples, depth
  frames, the clock, joint position commands) and nothing more;
- :attr:`World.truth` -- a :class:`wbc.world.truth.GroundTruth`, for
  **evaluation only**: events (grasp, lift, slip, drop, crush, collision), true
  squeeze forces, the partner's push, exact robot-obstacle distances, poses, a
  50 Hz history.

This module is the world's run time: the clock that advances MuJoCo and runs
every service on its own rate (the partner, the obstacles, the servo
set-points and the event monitor at the actor rate, the F/T sensor, the
camera), and the 50 Hz record.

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
from pathlib import Path

import numpy as np

from wbc.config.scenario import Scenario, default_scenario_path, load_scenario
from wbc.robot.model import RobotModel, load_robot
from wbc.world.box import BOX_BODY, BoxMonitor, ContactScan, slip_threshold
from wbc.world.camera import DepthCamera
from wbc.world.events import EventLog
from wbc.world.faults import FaultInjector
from wbc.world.hands import HANDS_BODY, palm_spread
from wbc.world.obstacles import DistanceOracle, Obstacles
from wbc.world.partner import Partner
from wbc.world.scene import build_scene, compile_scene
from wbc.world.sensors import PAD_BODY, PAD_GEOM, FTSensor
from wbc.world.servo import JointServo
from wbc.world.sim_robot import SimRobot
from wbc.world.truth import HISTORY_KEYS, GroundTruth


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
        ph = sc.physics
        self.dt = ph.timestep

        # ------------------------------------------------------------ the model
        scene = build_scene(sc, rm, camera=cam_on, visual_meshes=meshes)
        self.q0 = scene.q0
        self.parts = scene.parts
        self.box_center0, self.box_yaw0 = scene.box_center, scene.box_yaw
        self.partner_frame = scene.partner_frame
        self.person = scene.person
        self._partner_names = scene.partner_names
        self.mjcf = scene.mjcf
        self.model = compile_scene(scene, sc)
        self.data = mujoco.MjData(self.model)
        m, d = self.model, self.data
        u = scene.u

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
        #: the hands' three slide actuators (u, y, z)
        self.partner_actuators = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
                                           for a in self._partner_names["actuators"]])
        self._partner_q = np.array([m.jnt_qposadr[mujoco.mj_name2id(
            m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in self._partner_names["joints"]])
        d.qpos[self._partner_q[0]] = self.partner.initial_offset()
        d.ctrl[self.partner_actuators] = self.partner.eq
        self.obstacles = Obstacles(m, d, sc.obstacles)
        self.obstacles.update(0.0)
        self.ft = FTSensor(m, d, sc.ft_sensor, self.parts.ee_body, np.random.default_rng(
            [sc.seed, 2]))
        self.camera = DepthCamera(m, sc.camera, np.random.default_rng([sc.seed, 3])) \
            if cam_on else None
        self.events = EventLog()
        self.monitor = BoxMonitor(m, sc.box, self.events, sc.floor_z)
        #: the scenario's injected faults (wbc.world.faults)
        self.faults = FaultInjector(sc.faults, self.events, self.servo, self.partner,
                                    self.obstacles, sc.source)
        self.obstacles.update(0.0)
        self.box_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BOX_BODY)
        self.pad_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, PAD_BODY)
        self.hands_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, HANDS_BODY)
        self.contacts = ContactScan(m, self.pad_body, u)
        frame_ids = {link: rm.model.getFrameId(link) for link in rm.config.collision}
        self.distances = DistanceOracle(m, d, self.parts, self.obstacles, frame_ids)
        self._geom_link = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, gname): link
                           for gname, link in self.parts.capsule_geoms}
        self._geom_link[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, PAD_GEOM)] = PAD_BODY
        self._geom_obstacle = dict(zip(self.obstacles.geoms, self.obstacles.names, strict=True))
        self._collisions: set[tuple[str, str]] = set()
        self._box_struck: set[str] = set()   # obstacles touching the box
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
        #: the 50 Hz record (:data:`wbc.world.truth.HISTORY_KEYS`), if ``record``
        self.recorded: dict[str, list] = {k: [] for k in HISTORY_KEYS}
        mujoco.mj_forward(m, d)
        self._fwd_k = 0
        self.robot = SimRobot(self)
        self.truth = GroundTruth(self)
        self.physics_time = 0.0      #: s of wall time spent in mj_step (for the bench)
        self.step_until(0.0)         # the t = 0 services: first F/T sample, first frame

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
                if not self.faults.camera_dropped(k * self.dt):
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
        self.faults.actor(t)
        if self.servo.tick(t):
            self.events.add(t, "command_timeout", silence=t - (self.servo.t_last_command or 0))
        self.obstacles.update(t)
        sums = self.contacts.scan(d)
        was_dropped = self.monitor.dropped
        self.monitor.update(t_data, d, sums)
        if self.monitor.dropped and not was_dropped:
            self.partner.on_drop(t_data)
        self.partner.feel_slip(t, d.xpos[self.box_body], d.xmat[self.box_body],
                               d.xpos[self.hands_body], d.xmat[self.hands_body], sums.hand)
        d.ctrl[self.partner_actuators] = self.partner.step(
            t, d.xpos[self.box_body], d.actuator_force[self.partner_actuators])
        if sums.robot_obstacle or self._collisions:
            self._collision_events(t_data)
        if sums.box_obstacle or self._box_struck:
            self._box_struck_events(t_data, sums.box_obstacle)

    def _collision_events(self, t: float) -> None:
        pairs = self.contacts.robot_obstacle_pairs(self.data)
        now = {(self._geom_link.get(a, str(a)), self._geom_obstacle.get(b, str(b)))
               for a, b in pairs}
        for link, obs in sorted(now - self._collisions):
            self.events.add(t, "collision", link=link, obstacle=obs)
        for link, obs in sorted(self._collisions - now):
            self.events.add(t, "collision_end", link=link, obstacle=obs)
        self._collisions = now

    def _box_struck_events(self, t: float, now: dict[str, float]) -> None:
        for obs in sorted(set(now) - self._box_struck):
            self.events.add(t, "obstacle_box", obstacle=obs, force=now[obs])
        for obs in sorted(self._box_struck - set(now)):
            self.events.add(t, "obstacle_box_end", obstacle=obs)
        self._box_struck = set(now)

    def _sample_ft(self, k: int) -> None:
        self.forward()
        t = k * self.dt
        previous = self.ft.latest
        sample = self.ft.sample(t)
        sent = self.faults.wrench(t, sample, previous)
        if sent is not sample:                 # an injected fault (wbc.world.faults)
            self.ft.latest = sent
            if sent is previous and previous is not None:
                self.ft.seq = previous.seq     # re-sent: no new sequence number
        if self.record:
            self._record(t)

    def _record(self, t: float) -> None:
        h = self.recorded
        sums = self.contacts.scan(self.data)
        h["t"].append(t)
        h["pad_force"].append(sums.pad)
        h["hand_force"].append(sums.hand)
        h["intended_force"].append(self.partner.intended_force)
        h["partner_force"].append(self.truth.partner_push().applied)
        h["box_pos"].append(self.data.xpos[self.box_body].copy())
        h["pad_pos"].append(self.data.xpos[self.pad_body].copy())
        h["slip"].append(self.monitor.slip)
        h["min_distance"].append(self.distances.min_distance(1.0) if self.obstacles.names
                                 else np.inf)
        h["q"].append(self.servo.q())
        h["partner_pace"].append(self.partner.pace_rate)

    def close(self) -> None:
        if self.camera is not None:
            self.camera.close()

    def to_xml(self) -> str:
        """The whole world as MJCF (for the MuJoCo viewer: ``python -m mujoco.viewer``)."""
        return self.mjcf.to_xml()


def check_scenario(path: str | Path) -> Scenario:
    """Load the scenario at ``path`` and build its world as a run does (no
    simulation step, no camera, no record): what ``wbc check`` checks.  Returns
    the scenario; every mistake is a :class:`wbc.errors.ConfigError` naming the
    file, field and value."""
    world = World(path, camera=False, record=False)
    world.close()
    return world.scenario
