"""Faults inside the loop, one short carry each: ``wbc experiment faults --out DIR``.

Issue 16.  For each fault of :data:`FAULTS` a few seconds of the default
carry (partner 1, the teacher's stage: no learning, so each run takes a few
seconds) with the fault injected world-side (the scenario's ``faults:``,
:mod:`wbc.world.faults`) and detected controller-side from the sensors alone
(:mod:`wbc.transport.monitors`, :mod:`wbc.control.wrench_gate`).  Each run
records every command the controller sent (:class:`CommandRecorder`) and
checks it (:func:`command_check`: finite, within the joint position and
velocity limits), and writes one figure: the fault's signal, its detection
and the response over time.  ``DIR/faults.json`` has, per fault, the stop
reason, the messages, the detection time and the command check.

Like :mod:`wbc.transport.experiments` and :mod:`wbc.transport.teach`, this
module builds worlds; the controller in it sees the robot interface only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wbc.interface import RobotInterface

ROOT = Path(__file__).resolve().parents[2]

#: the fault runs by name: (what the figure's title says, run length s)
FAULTS: dict[str, tuple[str, float]] = {
    "ft_stale": ("F/T sensor stale: 0.3 s (hold, resume), then for good (stop)", 3.4),
    "ft_spike": ("F/T spikes: +50 N for one sample, -40 N for three", 2.8),
    "ft_nan": ("F/T NaN: one sample, then 0.8 s of them (stop)", 3.4),
    "camera_dropout": ("Depth camera drops out for 0.8 s: slow, hold, resume", 3.2),
    "partner_release": ("The partner lets go mid-carry", 3.0),
    "obstacle_appear": ("An obstacle appears inside L_min of the elbow", 3.2),
    "servo_stuck": ("Servo stuck: right_e1 from 1.5 s", 3.0),
    "servo_lag": ("Servo lag: right_s0 behind a 2 s first-order lag from 1.2 s", 4.2),
}

#: where the appearing obstacle is put: this far (m) from the elbow capsule's
#: surface, towards the robot's right (world -y), at the grasp posture
APPEAR_DISTANCE = 0.06


class CommandRecorder:
    """A :class:`~wbc.interface.RobotInterface` that passes everything to
    ``robot`` and keeps every command sent: ``sent`` is a list of ``(t s,
    q_target rad, dq_ff rad/s or None)``."""

    def __init__(self, robot: RobotInterface) -> None:
        self.robot = robot
        self.sent: list[tuple[float, np.ndarray, np.ndarray | None]] = []

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    @property
    def ft_frame(self) -> str:
        return self.robot.ft_frame

    @property
    def clock(self):
        return self.robot.clock

    def joint_state(self):
        return self.robot.joint_state()

    def wrench(self):
        return self.robot.wrench()

    def depth_frame(self):
        return self.robot.depth_frame()

    def command(self, q_target: np.ndarray, dq_ff: np.ndarray | None = None) -> None:
        self.sent.append((self.robot.clock.now(), np.array(q_target, dtype=float),
                          None if dq_ff is None else np.array(dq_ff, dtype=float)))
        self.robot.command(q_target, dq_ff)


def command_check(sent, q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray) -> dict:
    """Every command of ``sent`` (:attr:`CommandRecorder.sent`) against the
    limits: ``finite``; ``within_position`` (targets in ``[q_min, q_max]``,
    rad); ``within_velocity`` (feed-forward within ``±v_max``, rad/s);
    ``max_step_ratio``: the largest step between two consecutive targets over
    ``v_max dt`` (the velocity the targets imply; the loop's safe stop, which
    commands the measured joints, is the last)."""
    q = np.array([s[1] for s in sent])
    v = np.array([s[2] if s[2] is not None else np.zeros_like(s[1]) for s in sent])
    t = np.array([s[0] for s in sent])
    fin = bool(np.all(np.isfinite(q)) and np.all(np.isfinite(v)))
    eps = 1e-9
    dt = np.diff(t)
    step = np.abs(np.diff(q, axis=0)) / np.maximum(v_max * np.maximum(dt, 1e-6)[:, None], 1e-12)
    return {"commands": len(sent), "finite": fin,
            "within_position": bool(np.all(q >= q_min - eps) and np.all(q <= q_max + eps)),
            "within_velocity": bool(np.all(np.abs(v) <= v_max + eps)),
            "max_step_ratio": float(step[:-1].max()) if len(step) > 1 else 0.0,
            "stop_step_ratio": float(step[-1].max()) if len(step) else 0.0}


def fault_scenario(name: str):
    """The default scenario with fault ``name`` injected (partner 1; no
    obstacle but the appearing one, or for ``camera_dropout`` the forearm at
    rest where it waits; the camera, at 160 x 120, only for ``camera_dropout``)."""
    from wbc.config.scenario import scenario_from_dict
    from wbc.world.scenario import default_scenario_path, load_scenario

    sc = load_scenario(default_scenario_path())
    data = sc.model_dump(mode="json", exclude={"source"})
    forearm = data["obstacles"]
    data["obstacles"] = []
    data["camera"]["enabled"] = name == "camera_dropout"
    faults: list[dict[str, Any]] = {
        "ft_stale": [{"kind": "ft_stale", "start": 1.5, "duration": 0.3},
                     {"kind": "ft_stale", "start": 2.6}],
        "ft_spike": [{"kind": "ft_spike", "start": 1.6, "size": 50.0},
                     {"kind": "ft_spike", "start": 2.2, "size": -40.0, "duration": 0.06}],
        "ft_nan": [{"kind": "ft_nan", "start": 1.6},
                   {"kind": "ft_nan", "start": 2.2, "duration": 0.8}],
        "camera_dropout": [{"kind": "camera_dropout", "start": 1.5, "duration": 0.8}],
        "partner_release": [{"kind": "partner_release", "start": 2.0}],
        "obstacle_appear": [{"kind": "obstacle_appear", "start": 1.8, "duration": 1.0,
                             "obstacle": "intruder"}],
        "servo_stuck": [{"kind": "servo_stuck", "start": 1.5, "joint": "right_e1"}],
        "servo_lag": [{"kind": "servo_lag", "start": 1.2, "joint": "right_s0",
                       "time_constant": 2.0}],
    }[name]
    data["faults"] = faults
    if name == "camera_dropout":
        # the resting forearm, 0.5 m from the arm: perception has something to see
        data["obstacles"] = [dict(o, path=o["path"][:1]) for o in forearm]
        data["camera"].update(width=160, height=120)
    if name == "obstacle_appear":
        pos = _beside_elbow(sc)
        data["obstacles"] = [{"name": "intruder", "shape": "sphere", "size": [0.04],
                              "path": [{"t": 0.0, "pos": [float(x) for x in pos]}]}]
    return scenario_from_dict(data, source=sc.source)


def _beside_elbow(sc) -> np.ndarray:
    """A sphere centre (m, world) for a sphere of radius 0.04 m whose surface is
    ``APPEAR_DISTANCE`` from the elbow's capsule (``right_lower_elbow``: a
    sphere of 0.111 m about the frame's origin) at the scenario's start
    posture, on the robot's right (-y)."""
    from wbc.robot.model import load_robot

    model = load_robot(sc.robot_path())
    q = model.q_ref.copy()
    for k, v in sc.robot.q0.items():
        q[list(model.joint_names).index(k)] = v
    model.update(q)
    elbow = model.frame_pose(model.frame_id("right_lower_elbow")).translation
    radius = max(c.radius for c in model.config.collision["right_lower_elbow"])
    return elbow + np.array([0.0, -(radius + APPEAR_DISTANCE + 0.04), 0.0])


@dataclass
class FaultRun:
    """One fault run: the controller's log, what it sent, the world's events."""

    name: str
    log: Any
    sent: list
    events: list
    limits: dict
    check: dict
    history: dict
    #: per tick: ``pace``, ``servo_gap`` (rad, per joint), ``frame_age`` (s)
    series: dict = field(default_factory=dict)
    joint_names: tuple[str, ...] = ()

    def summary(self) -> dict:
        """The run for ``faults.json``."""
        fault_t = [e.time for e in self.events if e.kind == "fault"]
        return {"fault_starts_s": fault_t, "stopped": self.log.stopped,
                "ended_s": float(self.log.t[-1]) if self.log.t else float("nan"),
                "messages": list(self.log.messages), "commands": self.check,
                "events": [str(e) for e in self.events if e.kind not in ("fault_end",)]}


def run_fault(name: str, *, monitors: bool = True, duration: float | None = None,
              scenario=None) -> FaultRun:
    """Run fault ``name`` (:data:`FAULTS`) for its length (or ``duration`` s);
    ``monitors``: the loop's fault monitors on (off: the loop without them,
    for the figures' comparison)."""
    from wbc.config.carry import TEACHING_SAG_GAIN, CarryConfig, MonitorConfig
    from wbc.control.admittance import AdmittanceController, AdmittanceGains
    from wbc.stack import load_stack
    from wbc.transport.experiments import CARRY_FORCE_INTEGRAL, CARRY_STACK, perception_config
    from wbc.transport.loop import CarryController
    from wbc.transport.teach import TeacherStage
    from wbc.world.world import World

    if name not in FAULTS:
        from wbc.errors import WbcError

        raise WbcError(f"unknown fault run {name!r}; known: {', '.join(FAULTS)}")
    sc = scenario if scenario is not None else fault_scenario(name)
    world = World(sc)
    try:
        stack = load_stack(CARRY_STACK)
        model = stack.robot
        stage = TeacherStage.from_scenario(sc, model, world.robot.joint_state().q)
        source = None
        if sc.obstacles:
            if sc.camera.enabled:
                from wbc.perception.source import PerceptionSource

                source = PerceptionSource.from_config(world.robot, model,
                                                      perception_config(stack))
            else:
                from wbc.transport.sources import TruthObstacles

                source = TruthObstacles(world.truth, stack.repulsion.L_max + 0.1)
        robot = CommandRecorder(world.robot)
        cfg = CarryConfig(start_time=sc.carry.start_time, sag_gain=TEACHING_SAG_GAIN,
                          avoid_sag_gain=0.0, monitors=MonitorConfig(enabled=monitors))
        ctrl = CarryController(robot, stack, stage, cfg, admittance=AdmittanceController(
            AdmittanceGains(K_i=[0.0, 0.0, CARRY_FORCE_INTEGRAL])), obstacles=source)
        probe = _Probe(ctrl, source)
        ctrl.observe(probe)
        ctrl.run(duration if duration is not None else FAULTS[name][1])
        lim = model.limits
        check = command_check(robot.sent, lim.q_min, lim.q_max, lim.v_max)
        return FaultRun(name, ctrl.log, robot.sent, list(world.truth.events),
                        {"q_min": lim.q_min, "q_max": lim.q_max, "v_max": lim.v_max},
                        check, world.truth.history(), probe.arrays(),
                        tuple(model.joint_names))
    finally:
        world.close()


class _Probe:
    """Per tick: the pace, the servo monitor's gaps, the camera's frame age,
    whether the F/T gate is rejecting samples."""

    def __init__(self, ctrl, source) -> None:
        self.ctrl, self.source = ctrl, source
        self.pace: list[float] = []
        self.gap: list[np.ndarray] = []
        self.age: list[float] = []
        self.rejected: list[bool] = []

    def run_started(self, ctrl, n):
        pass

    def tick_done(self, ctrl, tick):
        self.pace.append(tick.pace)
        names = ctrl.pipeline.names
        self.gap.append(ctrl.pipeline["servo"].gap.copy() if "servo" in names
                        else tick.q - tick.q_prev if tick.q_prev is not None
                        else np.zeros_like(tick.q))
        gate = getattr(ctrl.pipeline["force"], "gate", None)
        self.rejected.append(bool(gate is not None and gate.rejected > 0))
        st = getattr(self.source, "state", None)
        self.age.append(float(getattr(st, "age", math.nan)) if st is not None else math.nan)

    def run_ended(self, ctrl):
        pass

    def arrays(self) -> dict:
        return {"pace": np.asarray(self.pace), "servo_gap": np.asarray(self.gap),
                "frame_age": np.asarray(self.age), "rejected": np.asarray(self.rejected)}


def detection_time(run: FaultRun, words: str) -> float:
    """The time (s) of the first log message containing ``words`` (nan: none)."""
    for m in run.log.messages:
        if words in m and m.startswith("t="):
            return float(m[2:m.index(":")])
    return math.nan


def run_faults(out: str | Path, names: list[str] | None = None,
               progress: Callable[[str], None] | None = None) -> dict:
    """Run every fault of :data:`FAULTS` (or ``names``), write a figure each
    (``DIR/fault_<name>.png``) and ``DIR/faults.json``; return the summary."""
    from wbc.outdir import write_json
    from wbc.transport.fault_figures import fault_figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda m: None)
    result: dict = {"faults": {}, "figures": []}
    for name in names or list(FAULTS):
        say(f"fault {name}")
        run = run_fault(name)
        bare = run_fault(name, monitors=False) if name in ("ft_spike", "partner_release",
                                                            "obstacle_appear") else None
        result["faults"][name] = run.summary()
        result["figures"].append(str(fault_figure(run, bare, out / f"fault_{name}.png",
                                                          FAULTS[name][0])))
        write_json(out / "faults.json", result)
    return result
