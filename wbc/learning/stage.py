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

Learning (:meth:`StagePrimitive.learn`, :func:`learn_carry`, :func:`learn_move`,
done by :mod:`wbc.learning.learn`): the demonstrations are fused by GMR
(:mod:`wbc.learning.gmr_fusion`; the fusion, with its covariance, is kept as
``stage.fusion``) and each DMP is fitted on the GMR mean with its exact
derivatives.  The nominal duration ``tau`` is the mean duration of the
demonstrations.

Execution: :meth:`StagePrimitive.step` once per control tick returns a
:class:`StageSample` (targets in world frame, SI units); :meth:`pause` /
:meth:`resume` stop and restart every DMP of the stage at one phase (a smooth time
warp); :meth:`rollout` gives the whole trajectory at once.  Generalisation:
:meth:`reset` with a new start, goal, force goal, orientation or duration.
Files: :meth:`StagePrimitive.save` / :func:`load_stage` (the format is
:mod:`wbc.learning.model_io`'s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.config.learning import LearnConfig
from wbc.errors import ConfigError
from wbc.learning import orientation as so3
from wbc.learning._blas import single_thread_blas
from wbc.learning.demos import Demonstration, as_demonstrations
from wbc.learning.dmp import DMP
from wbc.learning.force import ForceDMP
from wbc.learning.gmr_fusion import Fusion
from wbc.learning.learn import learn_parts
from wbc.learning.model_io import (
    STAGE_FORMAT,
    config_from_data,
    dmp_from_data,
    fusion_from_data,
    header,
    quaternion_from_data,
    read_model_file,
    task_from_dict,
    task_to_dict,
    write_model_file,
)
from wbc.learning.stage_data import StageKind, StageSample, StageTask, StageTrajectory
from wbc.learning.stepper import Coupling, PhaseStepper

__all__ = ["LearnConfig", "StageKind", "StagePrimitive", "StageSample", "StageTask",
           "StageTrajectory", "learn_carry", "learn_move", "load_stage", "save_stage",
           "stage_from_dict", "stage_to_dict"]

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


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
        when every demo has quaternions (:func:`wbc.learning.learn.learn_parts`).  BLAS
        runs single-threaded meanwhile (:mod:`wbc.learning._blas`).
        """
        with single_thread_blas():
            p = learn_parts(kind, demos, config or LearnConfig())
        return cls(p.kind, p.position, orientation=p.orientation,
                   start_orientation=p.start_orientation, goal_orientation=p.goal_orientation,
                   force=p.force, carry_orientation=p.carry_orientation, fusion=p.fusion,
                   chart_reference=p.chart_reference, config=p.config)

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
              force_start: float | None = None, force_goal: float | None = None,
              start_velocity: ArrayLike | None = None,
              goal_velocity: ArrayLike | None = None) -> None:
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
        self.position.configure(start=start, goal=goal, start_velocity=start_velocity,
                                goal_velocity=goal_velocity)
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

    def set_goal(self, goal: ArrayLike | None = None, *, force_goal: float | None = None,
                 goal_orientation: ArrayLike | None = None) -> None:
        """A new goal while the stage runs (e.g. the partner moved the target): followed
        without an acceleration jump (the moving goal (A8) keeps its value and decays to
        the new one, :meth:`PhaseStepper.set_goal`).  ``goal`` in the position's units,
        ``force_goal`` [N] (Carry), ``goal_orientation`` (Move, quaternion x, y, z, w)."""
        st = self._stepper
        if goal is not None:
            st.set_goal(np.asarray(goal, dtype=float), 0)
        if force_goal is not None:
            if self.force is None:
                raise ValueError("a move stage has no force profile")
            st.set_goal(np.array([float(force_goal)]), len(self._dmps) - 1)
        if goal_orientation is not None:
            if self.orientation is None or self._chart is None:
                raise ValueError("this stage does not plan orientation")
            self._goal_orientation = so3.normalize(np.asarray(goal_orientation, float))
            st.set_goal(self._chart.to_chart(self._goal_orientation), 1)

    def add_coupling(self, term: Coupling, on: str = "position") -> None:
        """Add a coupling term to the transformation system of the ``"position"``,
        ``"orientation"`` (chart) or ``"force"`` DMP: ``term(t, y, dy/dt, tau)`` returns an
        acceleration in that DMP's units per s² (e.g.
        :class:`~wbc.learning.coupling.ObstacleAvoidance`); kept across :meth:`reset`."""
        part = {"position": self.position, "orientation": self.orientation,
                "force": self.force}.get(on)
        if part is None:
            raise ValueError(f"on must name a DMP of this stage ({self._parts()}), got {on!r}")
        self._stepper.add_coupling(term, self._dmps.index(part))

    def closed_loop(self, alpha_px: float, alpha_py: float = 0.0) -> None:
        """Phase stopping on the measured position (Ijspeert et al. 2013): with
        ``step(dt, measured_position=...)`` the phase slows by ``1 / (1 + alpha_px |e|^2)``
        (``alpha_px`` in 1/unit²) and ``alpha_py e`` pulls the position DMP towards the
        measurement, ``e = measured - planned``; the whole stage slows together."""
        self._stepper.closed_loop(alpha_px, alpha_py, range(self.position.n_dims))

    def _parts(self) -> str:
        return ", ".join(n for n, d in (("position", self.position),
                                        ("orientation", self.orientation),
                                        ("force", self.force)) if d is not None)

    def step(self, dt: float, measured_position: ArrayLike | None = None) -> StageSample:
        """Advance by ``dt`` seconds of wall-clock time and return the new targets
        (``measured_position``: for :meth:`closed_loop`)."""
        st = self._stepper
        nd = self.position.n_dims
        if measured_position is None:
            st.advance(dt)
        else:
            meas = [math.nan] * st.n_dims
            meas[:nd] = np.asarray(measured_position, dtype=float).reshape(nd).tolist()
            st.advance(dt, meas)
        y, yd, ydd = st.y, st.yd, st.ydd
        if self._chart is not None:
            q, w, wd = self._chart.world_rates_scalar(y[nd:nd + 3], yd[nd:nd + 3],
                                                      ydd[nd:nd + 3])
            quat: NDArray[np.float64] | None = np.array(q)
            angv, anga = np.array(w), np.array(wd)
        else:
            quat, angv, anga = self._orientation, _ZERO3, _ZERO3
        u = st.sigma * st._inv_tau
        sample = StageSample(t=st.t, progress=u, phase=math.exp(-st._alpha * u),
                             speed=st.speed * st._stop, finished=u >= 1.0,
                             position=np.array(y[:nd]), velocity=np.array(yd[:nd]),
                             acceleration=np.array(ydd[:nd]), quaternion=quat,
                             angular_velocity=angv, angular_acceleration=anga)
        if self.force is not None:
            sample.force, sample.force_rate, sample.force_acceleration = y[nd], yd[nd], ydd[nd]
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

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """The JSON-able form of the stage (the layout of :mod:`wbc.learning.model_io`)."""
        task = self.task
        ori = None
        if self.orientation is not None:
            ori = {"start": task.start_orientation.tolist(),  # type: ignore[union-attr]
                   "goal": task.goal_orientation.tolist()}  # type: ignore[union-attr]
        return {
            **header(STAGE_FORMAT),
            "kind": self.kind, "duration": self.duration,
            "dmps": {"position": self.position.to_dict(),
                     "orientation": (None if self.orientation is None
                                     else self.orientation.to_dict()),
                     "force": None if self.force is None else self.force.to_dict()},
            "orientation": ori,
            "carry_orientation": None if task.orientation is None else task.orientation.tolist(),
            "chart_reference": (None if self.chart_reference is None
                                else self.chart_reference.tolist()),
            "task": task_to_dict(task),
            "learned_task": task_to_dict(self.learned_task),
            "config": self.config.model_dump(mode="json"),
            "fusion": None if self.fusion is None else self.fusion.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], path: str | Path = "<dict>") -> StagePrimitive:
        """Rebuild a stage from :meth:`to_dict`'s output; ConfigError (naming ``path``
        and the field) on bad data."""
        path = Path(path)
        kind = data.get("kind")
        if kind not in ("move", "carry"):
            raise ConfigError("expected 'move' or 'carry'", file=path, field="kind",
                              value=kind, has_value=True)
        dmps = data.get("dmps")
        if not isinstance(dmps, dict):
            raise ConfigError("missing the DMPs", file=path, field="dmps")
        position = dmp_from_data(dmps.get("position"), path, "dmps.position")
        orientation = (None if dmps.get("orientation") is None
                       else dmp_from_data(dmps["orientation"], path, "dmps.orientation"))
        force = (None if dmps.get("force") is None
                 else dmp_from_data(dmps["force"], path, "dmps.force", force=True))
        config = config_from_data(data.get("config"), path)
        fusion = (None if data.get("fusion") is None
                  else fusion_from_data(data["fusion"], path))
        ori = data.get("orientation")
        q_start = q_goal = None
        if orientation is not None:
            if not isinstance(ori, dict):
                raise ConfigError("a move stage with an orientation DMP needs start and goal",
                                  file=path, field="orientation")
            q_start = quaternion_from_data(ori.get("start"), path, "orientation.start")
            q_goal = quaternion_from_data(ori.get("goal"), path, "orientation.goal")
        q_carry = quaternion_from_data(data.get("carry_orientation"), path, "carry_orientation")
        q_ref = quaternion_from_data(data.get("chart_reference"), path, "chart_reference")
        try:
            stage = cls(kind, position, orientation=orientation,
                        force=force,  # type: ignore[arg-type]
                        start_orientation=q_start, goal_orientation=q_goal,
                        carry_orientation=q_carry, fusion=fusion, config=config,
                        chart_reference=q_ref)
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"inconsistent stage: {exc}", file=path) from None
        if data.get("learned_task") is not None:
            stage.learned_task = task_from_dict(data["learned_task"], path, "learned_task",
                                                position.n_dims)
        return stage

    def save(self, path: str | Path) -> Path:
        """Write the learned model (JSON, versioned, written atomically)."""
        return write_model_file(self.to_dict(), Path(path))

    @classmethod
    def load(cls, path: str | Path) -> StagePrimitive:
        """Read a stage written by :meth:`save`, ready to :meth:`step`."""
        path = Path(path)
        return cls.from_dict(read_model_file(path, STAGE_FORMAT), path)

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


def stage_to_dict(stage: StagePrimitive) -> dict[str, Any]:
    """The JSON-able form of a stage (:meth:`StagePrimitive.to_dict`)."""
    return stage.to_dict()


def stage_from_dict(data: dict[str, Any], path: str | Path = "<dict>") -> StagePrimitive:
    """Rebuild a stage from :func:`stage_to_dict`'s output; ConfigError on bad data."""
    return StagePrimitive.from_dict(data, path)


def save_stage(stage: StagePrimitive, path: str | Path) -> Path:
    """Write a learned stage primitive to ``path`` (JSON, versioned, written atomically)."""
    return stage.save(path)


def load_stage(path: str | Path) -> StagePrimitive:
    """Read a stage written by :func:`save_stage`, ready to :meth:`~StagePrimitive.step`."""
    return StagePrimitive.load(path)
