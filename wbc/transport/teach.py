"""Teaching in the world: record demonstrations of the Carry stage (NOTES §5, App. B).

In the paper one person holds the box against the robot's EE while another
drags the arm along the carry, four times; the EE path and the squeeze force
are recorded.  Here the "teacher" drags the simulated arm: it drives the EE
along the carry the partner knows (the scenario's ``carry``: a minimum-jerk
displacement from the lift cue), keeping the squeeze they feel is right
(a grip margin over the slip threshold ``m g / (2 μ)``), as a person does by
feel.  Each demonstration varies as a person's would: its own pace
(duration x 0.9-1.1), a start a little early or late, a smooth sideways
wander of a few mm, and a squeeze a little higher or lower.

The recording is what the robot's own sensors give at 50 Hz (the F/T rate):
the EE position from the joint encoders through the controller's kinematics,
and the F/T sensor's squeeze.  Times are from the lift cue.  Demonstrations
can be saved in the demonstration format (``wbc.learning.demos``), and users
can bring their own instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbc.control.admittance import AdmittanceController, AdmittanceGains
from wbc.learning.demos import Demonstration, save_demo


@dataclass
class TeacherStyle:
    """How one demonstration differs from the plan (drawn per demo)."""

    pace: float          # duration scale
    delay: float         # s, start relative to the cue
    wander: np.ndarray   # m, amplitude of a smooth sideways bump (world)
    grip: float          # squeeze as a multiple of the slip threshold

    @classmethod
    def draw(cls, rng: np.random.Generator, grip: float = 1.6) -> TeacherStyle:
        w = rng.normal(0.0, 0.004, size=3)
        return cls(pace=float(rng.uniform(0.9, 1.1)), delay=float(rng.uniform(-0.1, 0.15)),
                   wander=w, grip=float(grip * rng.uniform(0.92, 1.08)))


class TeacherStage:
    """The teacher's hand on the arm, seen as a stage primitive: a minimum-jerk
    displacement with the style's variations, and the squeeze they aim for."""

    kind = "carry"

    def __init__(self, start: np.ndarray, displacement: np.ndarray, duration: float,
                 force: float, style: TeacherStyle, ramp: float = 0.6) -> None:
        self.start = np.asarray(start, dtype=float)
        self.d = np.asarray(displacement, dtype=float)
        self.T = duration * style.pace
        self.style = style
        self.f = force
        self.ramp = ramp
        self.t = -style.delay
        self.force = True          # the controller checks a Carry stage has a force DMP

    def step(self, dt: float):
        from wbc.learning.stage import StageSample

        self.t += dt
        s = min(max(self.t / self.T, 0.0), 1.0)
        ph = 10 * s**3 - 15 * s**4 + 6 * s**5
        dph = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.T if 0.0 < s < 1.0 else 0.0
        bump = math.sin(math.pi * ph) ** 2
        dbump = 2 * math.sin(math.pi * ph) * math.cos(math.pi * ph) * math.pi * dph
        pos = self.start + ph * self.d + bump * self.style.wander
        vel = dph * self.d + dbump * self.style.wander
        z = np.zeros(3)
        return StageSample(t=self.t, progress=s, phase=1.0 - s, speed=1.0, finished=s >= 1.0,
                           position=pos, velocity=vel, acceleration=z, quaternion=None,
                           angular_velocity=z, angular_acceleration=z, force=self.f)


def teach_carry(scenario, n_demos: int = 4, seed: int = 0, grip: float = 1.6,
                settle: float = 1.0, out_dir: str | Path | None = None,
                on_demo: Callable[[int, int], None] | None = None) -> list[Demonstration]:
    """Record ``n_demos`` Carry demonstrations in the scenario's world.

    The world is the scenario without obstacles (teaching happens in a clear
    space); the teacher keeps ``grip`` x the slip threshold.  Returns the
    demonstrations (times from the cue, EE positions (world, m), squeeze (N));
    with ``out_dir``, also writes ``demo_<i>.csv`` there.
    """
    from wbc.stack import load_stack
    from wbc.transport.loop import CarryController
    from wbc.world.scenario import load_scenario
    from wbc.world.world import World

    sc = scenario if not isinstance(scenario, (str, Path)) else load_scenario(scenario)
    demos = []
    rng = np.random.default_rng([seed, 7])
    for i in range(n_demos):
        s = sc.model_copy(deep=True)
        s.obstacles = []
        s.camera.enabled = False
        world = World(s, camera=False)
        stack = load_stack(_stack_path())
        style = TeacherStyle.draw(rng, grip)
        model = stack.robot
        model.update(world.robot.joint_state().q)
        start = model.ee_pose().translation.copy()
        force = grip * world.truth.slip_threshold * style.grip / grip
        stage = TeacherStage(start, np.asarray(s.carry.displacement), s.carry.duration, force,
                             style)
        adm = AdmittanceController(AdmittanceGains())
        ctrl = CarryController(world.robot, stack, stage, admittance=adm,
                               start_time=s.carry.start_time)
        T = s.carry.start_time + s.carry.duration * style.pace + max(style.delay, 0) + settle
        log = ctrl.run(T).arrays()
        world.close()
        t = log["t"] - s.carry.start_time
        keep = (t >= 0.0)
        idx = np.flatnonzero(keep)[::2]                 # 50 Hz, the F/T rate
        demo = Demonstration.from_arrays(t[idx] - t[idx][0], log["ee"][idx], None,
                                         log["f_meas"][idx], source=f"teach demo {i}")
        demos.append(demo)
        if out_dir is not None:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            save_demo(demo, Path(out_dir) / f"demo_{i}.csv")
        if on_demo is not None:
            on_demo(i, n_demos)
    return demos


def _stack_path() -> Path:
    return Path(__file__).resolve().parents[2] / "tasks" / "avoid.yaml"
