"""Teaching in the world: record demonstrations of the Carry stage (NOTES §5, App. B).

In the paper one person holds the box against the robot's EE while another
drags the arm along the carry, four times; the EE path and the squeeze force
are recorded.  Here the "teacher" drags the simulated arm: it drives the EE
along the carry the partner knows (the scenario's ``carry``: a minimum-jerk
displacement from the lift cue), and squeezes by feel, as a person does.
Each demonstration varies as a person's would: its own pace (duration x
0.9-1.1), a start a little early or late, a smooth sideways wander of a few
mm, and a squeeze a little higher or lower (x 0.92-1.08).

**The teacher's squeeze** (:class:`TeacherGrip`) couples grip to load, as
people do (Johansson & Westling 1984: the grip force rises with the load
force when an object is lifted; Flanagan & Wing 1997):

- while the box still rests on its support, ``hold`` x the slip threshold
  ``m g / (2 μ)`` (1.6: a 60 % margin, the middle of the margins people use
  and of the simulated partners', 30-100 %); squeezing harder there only
  loads the support's friction, which lets go at lift-off and jolts the box;
- once it is carried (from ``delay`` s after the cue, over ``rise`` s, minimum
  jerk), ``carry`` x the threshold (2.2): during the carry the weight is not
  shared evenly (the partner's pace and posture drift), and with 2.2 one face
  alone holds 66 % of the weight by friction, and the pad holds the box's
  pitching moment when the shares differ by up to 11 N.

**The lift** (``lift`` m over ``lift_time`` s from the cue, minimum jerk,
then absorbed into the carry as it proceeds): the teacher starts lifting at
the cue instead of along the slow start of the minimum-jerk carry, so the
load moves onto the two carriers while the partner is still taking up their
share (the partner's over-lift on a box that has not left its support
otherwise saturates the friction of their palms), but gently: 4 mm over
1.2 s, a load ramp rather than a jerk (people ramp the load force before an
object moves: Johansson & Westling 1984).  The stand then unloads gradually
and the difference between the two squeezes, which its friction held while
the box rested on it, is let go as the box slides into the balance of the
two squeezes, slowly enough for the admittance to follow (issue 5; the
earlier 8 mm over 0.5 s unloaded the stand's last few N within one F/T
sample: with the 2 kg box of ``generalize``, 4-5 N of squeeze error).

The squeeze is regulated by the same admittance controller the robot uses
(the teacher's hand on the arm feels the force); it is smooth because the
profile is, and the four demonstrations average out the partner's tremor.

The recording is what the robot's own sensors give at 50 Hz (the F/T rate):
the EE position from the joint encoders through the controller's kinematics,
and the F/T sensor's filtered squeeze.  Times are from the lift cue.
Demonstrations can be saved in the demonstration format
(:mod:`wbc.learning.demos`), and users can bring their own instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wbc.control.admittance import AdmittanceController
from wbc.learning.demos import Demonstration, save_demo
from wbc.profiles import min_jerk, min_jerk_derivatives


@dataclass(frozen=True)
class TeacherGrip:
    """The teacher's squeeze and lift (see the module docstring).

    ``hold``/``carry``: multiples of the slip threshold ``m g / (2 μ)``;
    ``delay``/``rise`` (s, from the cue): when the squeeze firms up to
    ``carry``; ``lift`` (m) and ``lift_time`` (s): the prompt lift off the
    support.
    """

    hold: float = 1.6
    carry: float = 2.2
    delay: float = 0.6
    rise: float = 2.5
    lift: float = 0.004
    lift_time: float = 1.2

    def __post_init__(self) -> None:
        if not (self.hold > 0 and self.carry > 0):
            raise ValueError(f"grip multiples must be > 0, got {self.hold}, {self.carry}")
        if not (self.delay >= 0 and self.rise > 0 and self.lift >= 0 and self.lift_time > 0):
            raise ValueError("grip delay >= 0 s, rise > 0 s, lift >= 0 m, lift_time > 0 s")

    def factor(self, t: float) -> float:
        """The squeeze at ``t`` s from the cue, as a multiple of the slip threshold."""
        return self.hold + (self.carry - self.hold) * min_jerk((t - self.delay) / self.rise)


@dataclass
class TeacherStyle:
    """How one demonstration differs from the plan (drawn per demo)."""

    pace: float          # duration scale
    delay: float         # s, start relative to the cue
    wander: np.ndarray   # m, amplitude of a smooth sideways bump (world)
    grip: float          # squeeze scale (x the teacher's grip profile)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> TeacherStyle:
        w = rng.normal(0.0, 0.004, size=3)
        return cls(pace=float(rng.uniform(0.9, 1.1)), delay=float(rng.uniform(-0.1, 0.15)),
                   wander=w, grip=float(rng.uniform(0.92, 1.08)))


@dataclass
class TeacherStage:
    """The teacher's hand on the arm, seen as a stage primitive: a minimum-jerk
    displacement (m, world) with the style's variations and the prompt lift,
    and the squeeze profile (N) of :class:`TeacherGrip` times ``threshold``."""

    start: np.ndarray
    displacement: np.ndarray
    duration: float
    threshold: float
    style: TeacherStyle
    grip: TeacherGrip = field(default_factory=TeacherGrip)
    kind: str = "carry"

    @classmethod
    def from_scenario(cls, sc, model, q: np.ndarray, style: TeacherStyle | None = None,
                      grip: TeacherGrip | None = None) -> TeacherStage:
        """The scenario's carry (``sc.carry``: displacement m, duration s) from the EE
        position of ``model`` at the joints ``q`` (rad; the grasp), with the squeeze
        scaled to the box's slip threshold ``m g / (2 mu)`` (N); ``style`` default:
        the nominal teacher (pace 1, no delay, no wander, grip 1)."""
        from wbc.world.box import slip_threshold

        model.update(q)
        return cls(model.ee_pose().translation.copy(), np.asarray(sc.carry.displacement),
                   sc.carry.duration, slip_threshold(sc.box.mass, sc.box.friction),
                   style or TeacherStyle(pace=1.0, delay=0.0, wander=np.zeros(3), grip=1.0),
                   grip or TeacherGrip())

    def __post_init__(self) -> None:
        self.start = np.asarray(self.start, dtype=float)
        self.d = np.asarray(self.displacement, dtype=float)
        self.T = self.duration * self.style.pace
        self.t = -self.style.delay
        self.force = True          # the controller checks a Carry stage has a force DMP

    def step(self, dt: float):
        from wbc.learning.stage import StageSample

        self.t += dt
        s = min(max(self.t / self.T, 0.0), 1.0)
        ph, dph = min_jerk(s), min_jerk_derivatives(s)[0]
        dph /= self.T
        bump = math.sin(math.pi * ph) ** 2
        dbump = 2 * math.sin(math.pi * ph) * math.cos(math.pi * ph) * math.pi * dph
        pos = self.start + ph * self.d + bump * self.style.wander
        vel = dph * self.d + dbump * self.style.wander
        g = self.grip
        if g.lift > 0:
            la, dla = (min_jerk(self.t / g.lift_time),
                        min_jerk_derivatives(self.t / g.lift_time)[0])
            pos[2] += g.lift * la * (1.0 - ph)
            vel[2] += g.lift * (dla / g.lift_time * (1.0 - ph) - la * dph)
        z = np.zeros(3)
        force = self.threshold * self.style.grip * g.factor(self.t)
        return StageSample(t=self.t, progress=s, phase=1.0 - s, speed=1.0, finished=s >= 1.0,
                           position=pos, velocity=vel, acceleration=z, quaternion=None,
                           angular_velocity=z, angular_acceleration=z, force=force)


def teach_carry(scenario, n_demos: int = 4, seed: int = 0, grip: TeacherGrip | None = None,
                settle: float = 1.0, out_dir: str | Path | None = None,
                on_demo: Callable[[int, int], None] | None = None,
                hook: Callable | None = None) -> list[Demonstration]:
    """Record ``n_demos`` Carry demonstrations in the scenario's world.

    The world is the scenario without obstacles (teaching happens in a clear
    space); the teacher squeezes and lifts as ``grip`` says (default
    :class:`TeacherGrip`).  Returns the demonstrations (times from the cue, EE
    positions (world, m), filtered F/T squeeze (N), at 50 Hz); with
    ``out_dir``, also writes ``demo_<i>.csv`` there.  ``hook(controller,
    world)`` is called before each demonstration starts (e.g. to attach a live
    view); ``on_demo(i, n)`` after each.
    """
    from wbc.config.carry import TEACHING_SAG_GAIN, CarryConfig
    from wbc.stack import load_stack
    from wbc.transport.loop import CarryController
    from wbc.world.scenario import load_scenario
    from wbc.world.world import World

    sc = scenario if not isinstance(scenario, (str, Path)) else load_scenario(scenario)
    grip = grip or TeacherGrip()
    demos = []
    rng = np.random.default_rng([seed, 7])
    for i in range(n_demos):
        s = sc.model_copy(deep=True)
        s.obstacles = []
        s.camera.enabled = False
        world = World(s, camera=False)
        stack = load_stack(_stack_path())
        style = TeacherStyle.draw(rng)
        # (the teacher feels the box: the squeeze is scaled to its slip threshold)
        stage = TeacherStage.from_scenario(s, stack.robot, world.robot.joint_state().q, style,
                                           grip)
        ctrl = CarryController(world.robot, stack, stage, CarryConfig(
            start_time=s.carry.start_time, sag_gain=TEACHING_SAG_GAIN, avoid_sag_gain=0.0,
            servo_lead=False, oscillation={"enabled": False}, pacing={"enabled": False}),
            admittance=AdmittanceController())
        if hook is not None:
            hook(ctrl, world)
        T = s.carry.start_time + s.carry.duration * style.pace + max(style.delay, 0) + settle
        log = ctrl.run(T).arrays()
        world.close()
        t = log["t"] - s.carry.start_time
        idx = np.flatnonzero(t >= 0.0)[::2]                 # 50 Hz, the F/T rate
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
