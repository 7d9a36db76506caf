"""The stage primitive: all DMPs of one stage ("Move" or "Carry") on one phase.

* **Move** (to the box): the EE pose.  Position ``x, y, z`` [m, world] by a 3-D DMP,
  orientation by a 3-D DMP in the log-map chart about the start orientation
  (:mod:`wbc.learning.orientation`), i.e. 6 DMPs that stay on SO(3) where the paper
  uses 7 (NOTES.md).  If the demonstrations carry no quaternions the Move stage is
  position-only.
* **Carry** (with the partner): ``x, y, z`` and the squeeze force ``f`` [N] (the
  paper's 4 DMPs); the force DMP (A11-A13) has its own gains ``N, M``.  The
  orientation is held constant (the paper keeps it constant; the QP tracks it): the
  average of the demonstrations, or the one given to :meth:`StagePrimitive.reset`.

Learning (:meth:`StagePrimitive.learn`, :func:`learn_carry`, :func:`learn_move`):
the demonstrations are fused by GMR (:mod:`wbc.learning.gmr_fusion`; the fusion,
with its covariance, is kept as ``stage.fusion``) and each DMP is fitted on the GMR
mean with its exact derivatives.  The nominal duration ``tau`` is the mean duration
of the demonstrations.

Execution: :meth:`StagePrimitive.step` once per control tick returns a
:class:`StageSample` (targets in world frame, SI units); :meth:`pause` /
:meth:`resume` stop and restart every DMP of the stage at one phase (a smooth time
warp); :meth:`rollout` gives the whole trajectory at once.  Generalisation:
:meth:`reset` with a new start, goal, force goal, orientation or duration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field

from wbc.learning import orientation as so3
from wbc.learning._blas import single_thread_blas
from wbc.learning.canonical import ALPHA_PHASE
from wbc.learning.demos import Demonstration, as_demonstrations
from wbc.learning.dmp import (
    ALPHA_GOAL,
    AMPLITUDE_TOL,
    DEFAULT_D,
    DMP,
    FitMethod,
    PhaseStepper,
    Scaling,
)
from wbc.learning.force import DEFAULT_N, ForceDMP
from wbc.learning.gmr_fusion import Fusion, FusionConfig, fuse

StageKind = Literal["move", "carry"]

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)
#: largest rotation from the average orientation accepted in Move demonstrations
MAX_CHART_ANGLE = 0.9 * math.pi


class LearnConfig(BaseModel):
    """How a stage is learned (loadable from YAML with ``wbc.config.load_model``).

    Defaults are the paper's (Appendix C): ``D = N = 25``, ``K = M = 25^2/4``,
    40 basis functions.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    n_basis: int = Field(default=40, ge=2)
    #: damping and stiffness of the motion DMPs (A10); K = D^2/4 if None
    D: float = Field(default=DEFAULT_D, gt=0.0)
    K: float | None = Field(default=None, gt=0.0)
    #: damping N and stiffness M of the force DMP (A11); M = N^2/4 if None
    force_N: float = Field(default=DEFAULT_N, gt=0.0)
    force_M: float | None = Field(default=None, gt=0.0)
    alpha_phase: float = Field(default=ALPHA_PHASE, gt=0.0)
    alpha_goal: float = Field(default=ALPHA_GOAL, gt=0.0)
    moving_goal: bool = True
    position_scaling: Scaling = "axis"
    orientation_scaling: Scaling = "axis"
    amplitude_tol: float = Field(default=AMPLITUDE_TOL, ge=0.0, lt=1.0)
    fit_method: FitMethod = "rollout"
    fusion: FusionConfig = FusionConfig()


@dataclass(frozen=True)
class StageTask:
    """Where and how a stage runs: the generalisation parameters.

    ``start``/``goal`` [m] world; ``duration`` [s] (= ``tau``); Move: ``start_orientation``
    and ``goal_orientation`` (unit quaternions, scalar last); Carry: ``orientation``
    (held constant, None if unknown) and ``force_start``/``force_goal`` [N].
    """

    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    duration: float
    start_orientation: NDArray[np.float64] | None = None
    goal_orientation: NDArray[np.float64] | None = None
    orientation: NDArray[np.float64] | None = None
    force_start: float | None = None
    force_goal: float | None = None


@dataclass(slots=True)
class StageSample:
    """The targets of one control tick (world frame, SI units).

    ``t`` is wall-clock time since :meth:`StagePrimitive.reset` [s] (pauses included),
    ``progress`` the phase time over the duration (0 at start, 1 at the nominal end),
    ``phase`` the ``s`` of (A3), ``speed`` the time-scaling factor (1 running, 0
    paused).  ``quaternion`` is scalar-last; ``force*`` are None for a Move stage.
    Arrays are fresh per tick except the constant ones of a Carry stage (the held
    orientation and zero angular rates), which are read-only.
    """

    t: float
    progress: float
    phase: float
    speed: float
    finished: bool
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    quaternion: NDArray[np.float64] | None
    angular_velocity: NDArray[np.float64]
    angular_acceleration: NDArray[np.float64]
    force: float | None = None
    force_rate: float | None = None
    force_acceleration: float | None = None


@dataclass(frozen=True)
class StageTrajectory:
    """A whole rollout: arrays over ``t`` [s] (``(n,)``, ``(n, 3)``, ``(n, 4)``)."""

    t: NDArray[np.float64]
    progress: NDArray[np.float64]
    phase: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    quaternion: NDArray[np.float64] | None
    angular_velocity: NDArray[np.float64]
    angular_acceleration: NDArray[np.float64]
    force: NDArray[np.float64] | None = None
    force_rate: NDArray[np.float64] | None = None
    force_acceleration: NDArray[np.float64] | None = None


class StagePrimitive:
    """The DMPs of one stage, stepped together on one phase.

    Build it with :meth:`learn` (or :func:`learn_carry` / :func:`learn_move`), or from
    already fitted DMPs.  ``position`` is a 3-D :class:`~wbc.learning.dmp.DMP`;
    ``orientation`` (Move) a 3-D DMP in the chart about ``start_orientation``;
    ``force`` (Carry) a :class:`~wbc.learning.force.ForceDMP`.
    """

    def __init__(self, kind: StageKind, position: DMP, *, orientation: DMP | None = None,
                 start_orientation: ArrayLike | None = None,
                 goal_orientation: ArrayLike | None = None, force: ForceDMP | None = None,
                 carry_orientation: ArrayLike | None = None, fusion: Fusion | None = None,
                 chart_reference: ArrayLike | None = None,
                 config: LearnConfig | None = None) -> None:
        if kind not in ("move", "carry"):
            raise ValueError(f"kind must be 'move' or 'carry', got {kind!r}")
        if position.n_dims != 3:
            raise ValueError("the position DMP must have 3 dimensions")
        if kind == "carry" and force is None:
            raise ValueError("a carry stage needs a force DMP")
        if kind == "move" and force is not None:
            raise ValueError("a move stage has no force DMP")
        if orientation is not None:
            if kind != "move":
                raise ValueError("only a move stage learns orientation")
            if orientation.n_dims != 3 or start_orientation is None:
                raise ValueError("the orientation DMP is 3-D and needs start_orientation")
        self.kind: StageKind = kind
        self.position = position
        self.orientation = orientation
        self.force = force
        self.fusion = fusion
        self.config = config or LearnConfig()
        #: the average orientation whose chart the fused Move signals are written in
        self.chart_reference = None if chart_reference is None else so3.normalize(
            np.asarray(chart_reference, dtype=float))
        self._dmps: list[DMP] = [position]
        self._chart: so3.OrientationChart | None = None
        self._goal_orientation: NDArray[np.float64] | None = None
        if orientation is not None:
            self._chart = so3.OrientationChart(np.asarray(start_orientation, dtype=float))
            self._goal_orientation = (self._chart.from_chart(orientation.goal)
                                      if goal_orientation is None
                                      else so3.normalize(np.asarray(goal_orientation, float)))
            self._dmps.append(orientation)
        if force is not None:
            self._dmps.append(force)
        self._orientation: NDArray[np.float64] | None = None
        if carry_orientation is not None:
            self._orientation = so3.normalize(np.asarray(carry_orientation, dtype=float))
            self._orientation.setflags(write=False)
        tau = position.tau
        for d in self._dmps[1:]:
            if not math.isclose(d.tau, tau, rel_tol=1e-9):
                raise ValueError("all DMPs of a stage share one duration tau")
            d.tau = tau
        self.learned_task: StageTask = self.task
        self._stepper_obj: PhaseStepper | None = None  # built on first use (tables: ~10 ms)

    # ------------------------------------------------------------------ learning
    @classmethod
    def learn(cls, kind: StageKind, demos: Sequence[Demonstration | Sequence[Any]],
              config: LearnConfig | None = None) -> StagePrimitive:
        """Fuse ``demos`` by GMR and fit the stage's DMPs on the fused mean.

        ``demos``: :class:`Demonstration` objects or tuples ``(t, position, quaternion,
        force)`` (validated like files).  Carry needs ``force``; Move learns orientation
        when every demo has quaternions.  BLAS runs single-threaded meanwhile
        (:mod:`wbc.learning._blas`).
        """
        with single_thread_blas():
            return cls._learn(kind, demos, config or LearnConfig())

    @classmethod
    def _learn(cls, kind: StageKind, demos: Sequence[Demonstration | Sequence[Any]],
               cfg: LearnConfig) -> StagePrimitive:
        demos = as_demonstrations(demos)
        if not demos:
            raise ValueError("need at least one demonstration")
        have_q = [d.quaternion is not None for d in demos]
        if kind == "carry":
            missing = [d.source or str(i) for i, d in enumerate(demos) if d.force is None]
            if missing:
                raise ValueError(f"a carry stage needs the force column; missing in {missing}")
        elif kind != "move":
            raise ValueError(f"kind must be 'move' or 'carry', got {kind!r}")
        if kind == "move" and any(have_q) and not all(have_q):
            raise ValueError("either every move demonstration has quaternions or none has")

        def motion_dmp(names: Sequence[str], scaling: Scaling) -> DMP:
            return DMP(3, n_basis=cfg.n_basis, D=cfg.D, K=cfg.K, alpha_phase=cfg.alpha_phase,
                       alpha_goal=cfg.alpha_goal, moving_goal=cfg.moving_goal, scaling=scaling,
                       amplitude_tol=cfg.amplitude_tol, names=names)

        position = motion_dmp(("x", "y", "z"), cfg.position_scaling)
        if kind == "carry":
            series = [(d.t, d.signals(with_force=True)) for d in demos]
            fusion = fuse(series, names=("x", "y", "z", "f"), config=cfg.fusion)
            mean, d1, d2 = fusion.derivatives()
            t = fusion.t
            position.fit(t, mean[:, :3], d1[:, :3], d2[:, :3], method=cfg.fit_method)
            force = ForceDMP(N=cfg.force_N, M=cfg.force_M, n_basis=cfg.n_basis,
                             alpha_phase=cfg.alpha_phase, alpha_goal=cfg.alpha_goal,
                             moving_goal=cfg.moving_goal, amplitude_tol=cfg.amplitude_tol)
            force.fit(t, mean[:, 3:], d1[:, 3:], d2[:, 3:], method=cfg.fit_method)
            carry_q = None
            if all(have_q):
                carry_q = so3.mean(np.vstack([d.quaternion for d in demos]))  # type: ignore[misc]
            return cls("carry", position, force=force, carry_orientation=carry_q,
                       fusion=fusion, config=cfg)

        if not all(have_q):
            series = [(d.t, d.position) for d in demos]
            fusion = fuse(series, names=("x", "y", "z"), config=cfg.fusion)
            mean, d1, d2 = fusion.derivatives()
            position.fit(fusion.t, mean, d1, d2, method=cfg.fit_method)
            return cls("move", position, fusion=fusion, config=cfg)

        quats = [d.quaternion for d in demos]
        ref = so3.mean(np.vstack(quats))  # type: ignore[arg-type]
        ref_chart = so3.OrientationChart(ref)
        series = []
        for d in demos:
            r = ref_chart.to_chart(d.quaternion)
            worst = int(np.argmax(np.linalg.norm(r, axis=1)))
            if np.linalg.norm(r[worst]) > MAX_CHART_ANGLE:
                raise ValueError(f"{d.source or 'a demonstration'}: orientation at sample "
                                 f"{worst} is {math.degrees(np.linalg.norm(r[worst])):.0f} deg "
                                 "from the average; the log-map chart needs < 162 deg")
            series.append((d.t, np.column_stack([d.position, r])))
        fusion = fuse(series, names=("x", "y", "z", "rx", "ry", "rz"), config=cfg.fusion)
        mean, d1, d2 = fusion.derivatives()
        t = fusion.t
        position.fit(t, mean[:, :3], d1[:, :3], d2[:, :3], method=cfg.fit_method)
        q_path = ref_chart.from_chart(mean[:, 3:])
        start_q = q_path[0]
        r_start = so3.OrientationChart(start_q).to_chart(q_path)
        orientation = motion_dmp(("rx", "ry", "rz"), cfg.orientation_scaling)
        orientation.fit(t, r_start, method=cfg.fit_method)
        return cls("move", position, orientation=orientation, start_orientation=start_q,
                   goal_orientation=q_path[-1], fusion=fusion, chart_reference=ref, config=cfg)

    # ------------------------------------------------------------------ the task
    @property
    def duration(self) -> float:
        """Nominal duration ``tau`` [s] of the current task."""
        return self.position.tau

    @property
    def task(self) -> StageTask:
        """The current generalisation parameters (copies)."""
        return StageTask(
            start=self.position.start, goal=self.position.goal, duration=self.position.tau,
            start_orientation=None if self._chart is None else self._chart.origin.copy(),
            goal_orientation=(None if self._goal_orientation is None
                              else self._goal_orientation.copy()),
            orientation=None if self._orientation is None else self._orientation.copy(),
            force_start=None if self.force is None else float(self.force.start[0]),
            force_goal=None if self.force is None else float(self.force.goal[0]))

    def reset(self, task: StageTask | None = None, *, start: ArrayLike | None = None,
              goal: ArrayLike | None = None, duration: float | None = None,
              start_orientation: ArrayLike | None = None,
              goal_orientation: ArrayLike | None = None, orientation: ArrayLike | None = None,
              force_start: float | None = None, force_goal: float | None = None) -> None:
        """Restart at ``t = 0`` (running, speed 1), optionally with a new task.

        Generalisation (Fig. C3): a new ``start``/``goal`` [m], ``duration`` [s] (time
        scaling), Move ``start_orientation``/``goal_orientation`` (quaternions; the
        goal orientation stays the learned world orientation unless given), Carry
        ``orientation`` (held constant) and ``force_start``/``force_goal`` [N] (a
        heavier box: raise both to shift the profile, or the goal alone to ramp
        towards it).  Unspecified values keep the current task; ``reset(stage.learned_task)``
        restores the learned one.  Keyword values override ``task``.
        """
        if task is not None:
            start = task.start if start is None else start
            goal = task.goal if goal is None else goal
            duration = task.duration if duration is None else duration
            start_orientation = (task.start_orientation if start_orientation is None
                                 else start_orientation)
            goal_orientation = (task.goal_orientation if goal_orientation is None
                                else goal_orientation)
            orientation = task.orientation if orientation is None else orientation
            force_start = task.force_start if force_start is None else force_start
            force_goal = task.force_goal if force_goal is None else force_goal
        if duration is not None:
            for d in self._dmps:
                d.tau = duration
        self.position.configure(start=start, goal=goal)
        if self.orientation is not None:
            assert self._chart is not None and self._goal_orientation is not None
            if start_orientation is not None:
                self._chart = so3.OrientationChart(np.asarray(start_orientation, dtype=float))
            if goal_orientation is not None:
                self._goal_orientation = so3.normalize(np.asarray(goal_orientation, float))
            r_goal = self._chart.to_chart(self._goal_orientation)
            self.orientation.configure(start=np.zeros(3), goal=r_goal)
        elif start_orientation is not None or goal_orientation is not None:
            raise ValueError("this stage does not plan orientation (use orientation= for carry)")
        if orientation is not None:
            if self.kind != "carry":
                raise ValueError("orientation= is the held orientation of a carry stage")
            self._orientation = so3.normalize(np.asarray(orientation, dtype=float))
            self._orientation.setflags(write=False)
        if self.force is not None:
            self.force.configure(start=None if force_start is None else [float(force_start)],
                                 goal=None if force_goal is None else [float(force_goal)])
        elif force_start is not None or force_goal is not None:
            raise ValueError("a move stage has no force profile")
        if self._stepper_obj is None:
            self._stepper_obj = PhaseStepper(self._dmps)
        else:
            self._stepper_obj.reset()

    # ------------------------------------------------------------------ execution
    @property
    def _stepper(self) -> PhaseStepper:
        """The phase-locked stepper of the stage's DMPs; its forcing tables are built on
        first use and rebuilt by :meth:`reset` (call it before the control loop)."""
        if self._stepper_obj is None:
            self._stepper_obj = PhaseStepper(self._dmps)
        return self._stepper_obj

    @property
    def t(self) -> float:
        """Wall-clock time since :meth:`reset` [s]."""
        return self._stepper.t

    @property
    def progress(self) -> float:
        return self._stepper.progress

    @property
    def phase(self) -> float:
        return self._stepper.phase

    @property
    def speed(self) -> float:
        return self._stepper.speed

    @property
    def paused(self) -> bool:
        return self._stepper.paused

    @property
    def finished(self) -> bool:
        """True once the nominal duration of phase time has elapsed (progress >= 1)."""
        return self._stepper.progress >= 1.0

    def pause(self, ramp: float = 0.2) -> None:
        """The partner stops: every DMP slows to a halt at one phase over ``ramp`` s."""
        self._stepper.pause(ramp)

    def resume(self, ramp: float = 0.2) -> None:
        """Speed back up to nominal over ``ramp`` s, from the phase the pause left."""
        self._stepper.resume(ramp)

    def set_speed(self, speed: float, ramp: float = 0.2) -> None:
        """Time-scale the rest of the stage by ``speed`` (1 nominal, 0 paused)."""
        self._stepper.set_speed(speed, ramp)

    def step(self, dt: float) -> StageSample:
        """Advance by ``dt`` seconds of wall-clock time and return the new targets."""
        st = self._stepper
        st.advance(dt)
        y, yd, ydd = st.y, st.yd, st.ydd
        if self._chart is not None:
            q, w, wd = self._chart.world_rates_scalar(y[3:6], yd[3:6], ydd[3:6])
            quat: NDArray[np.float64] | None = np.array(q)
            angv, anga = np.array(w), np.array(wd)
        else:
            quat, angv, anga = self._orientation, _ZERO3, _ZERO3
        u = st.sigma * st._inv_tau
        sample = StageSample(t=st.t, progress=u, phase=math.exp(-st._alpha * u),
                             speed=st.speed, finished=u >= 1.0, position=np.array(y[:3]),
                             velocity=np.array(yd[:3]), acceleration=np.array(ydd[:3]),
                             quaternion=quat, angular_velocity=angv, angular_acceleration=anga)
        if self.force is not None:
            sample.force, sample.force_rate, sample.force_acceleration = y[3], yd[3], ydd[3]
        return sample

    def rollout(self, dt: float = 0.01, t_end: float | None = None) -> StageTrajectory:
        """The whole trajectory at nominal speed from the current task, vectorised.

        Does not disturb :meth:`step`'s state.  ``t_end`` defaults to the duration.
        """
        pos = self.position.rollout(dt, t_end)
        t = pos.t
        n = t.size
        if self.orientation is not None:
            assert self._chart is not None
            ori = self.orientation.rollout(dt, t_end)
            quat, angv, anga = self._chart.world_rates(ori.y, ori.yd, ori.ydd)
        else:
            quat = None if self._orientation is None else np.tile(self._orientation, (n, 1))
            angv = np.zeros((n, 3))
            anga = np.zeros((n, 3))
        force = self.force.rollout(dt, t_end) if self.force is not None else None
        return StageTrajectory(
            t=t, progress=t / self.duration, phase=pos.phase, position=pos.y, velocity=pos.yd,
            acceleration=pos.ydd, quaternion=quat, angular_velocity=angv,
            angular_acceleration=anga,
            force=None if force is None else force.y[:, 0],
            force_rate=None if force is None else force.yd[:, 0],
            force_acceleration=None if force is None else force.ydd[:, 0])

    # ------------------------------------------------------------------ output
    def plot_fusion(self, path: str | Path | None = None,
                    demos: Sequence[Demonstration] | None = None) -> Any:
        """Plot the GMR fusion (mean, ±2σ, the demonstrations as dots), like Fig. B2."""
        if self.fusion is None:
            raise ValueError("this stage was not learned by GMR")
        series = None
        if demos is not None:
            demos = as_demonstrations(demos)
            if self.kind == "carry":
                series = [(d.t, d.signals(True)) for d in demos]
            elif self.chart_reference is not None:
                ch = so3.OrientationChart(self.chart_reference)
                series = [(d.t, np.column_stack([d.position, ch.to_chart(d.quaternion)]))
                          for d in demos]
            else:
                series = [(d.t, d.position) for d in demos]
        units = {"x": "m", "y": "m", "z": "m", "f": "N", "rx": "rad", "ry": "rad", "rz": "rad"}
        return self.fusion.plot(path, demos=series, units=[units.get(n, "") for n in
                                                           self.fusion.names],
                                title=f"{self.kind.capitalize()} stage: GMR over "
                                      f"{len(self.fusion.durations)} demonstrations "
                                      f"({self.fusion.n_components} components)")

    def save(self, path: str | Path) -> Path:
        """Write the learned model (see :mod:`wbc.learning.model_io`)."""
        from wbc.learning.model_io import save_stage

        return save_stage(self, path)

    @classmethod
    def load(cls, path: str | Path) -> StagePrimitive:
        from wbc.learning.model_io import load_stage

        return load_stage(path)

    def __repr__(self) -> str:
        parts = [f"position={self.position.n_dims}-D"]
        if self.orientation is not None:
            parts.append("orientation=3-D (log map)")
        if self.force is not None:
            parts.append("force=1-D")
        return (f"StagePrimitive({self.kind!r}, {', '.join(parts)}, "
                f"duration={self.duration:.3g} s)")


def learn_carry(demos: Sequence[Demonstration | Sequence[Any]],
                config: LearnConfig | None = None) -> StagePrimitive:
    """Learn a Carry stage (x, y, z, squeeze force) from demonstrations in one call.

    ``demos``: :class:`Demonstration` objects (e.g. from :func:`~wbc.learning.demos.load_demos`)
    or tuples ``(t [s], position (n,3) [m], quaternion (n,4) or None, force (n,) [N])``.
    """
    return StagePrimitive.learn("carry", demos, config)


def learn_move(demos: Sequence[Demonstration | Sequence[Any]],
               config: LearnConfig | None = None) -> StagePrimitive:
    """Learn a Move stage (EE pose) from demonstrations in one call (see :func:`learn_carry`)."""
    return StagePrimitive.learn("move", demos, config)
